"""Writes the hostile suite's inputs into DIR (argv[1]) from the fuzz seeds.

big.bvh: the generic seed's rig with channels on the root only and
1,000,000 frames of zeros (12 MB of text, ~1.4 GB to turn into poses: more
than the suite's memory limit). slow.bvh: the same rig, 300,000 frames (a
parse of a few hundred ms). nul.bvh: a NUL byte inside a keyword.
"""
import re
import sys

out = sys.argv[1]
seed = open("fuzz/seeds/bvh/generic.bvh", "rb").read()
hier = seed.split(b"MOTION")[0]
first = True


def root_only(m):
    global first
    if first:
        first = False
        return m.group(0)
    return m.group(1) + b"CHANNELS 0"


hier = re.sub(rb"(\s*)CHANNELS [^\n]*", root_only, hier)
row = b"0 90 0 0 0 0\n"
for name, frames in (("big.bvh", 1_000_000), ("slow.bvh", 300_000)):
    with open(f"{out}/{name}", "wb") as f:
        f.write(hier + b"MOTION\nFrames: %d\nFrame Time: 0.008333\n" % frames + row * frames)
open(f"{out}/nul.bvh", "wb").write(b"HIERARCHY\nRO\x00OT Hips\n{\n")
