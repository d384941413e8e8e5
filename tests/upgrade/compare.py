"""Compares two catalogs of extension pgmotion's objects (catalog.sql
output: identity TAB definition per line) and says exactly what differs:
objects only in the fresh install (the upgrade script misses them),
objects only after the upgrade (it should drop them), and objects whose
definition or comment differs. Exit 1 when anything differs."""

import sys


def read(path):
    out = {}
    for line in open(path, encoding="utf-8"):
        line = line.rstrip("\n")
        if not line:
            continue
        ident, _, rest = line.partition("\t")
        out.setdefault(ident, []).append(rest)
    return {k: "\n".join(sorted(v)) for k, v in out.items()}


def main(upgraded_path, fresh_path, script):
    up, fresh = read(upgraded_path), read(fresh_path)
    missing = sorted(set(fresh) - set(up))
    extra = sorted(set(up) - set(fresh))
    differ = sorted(k for k in set(up) & set(fresh) if up[k] != fresh[k])
    for k in missing:
        print(f"MISSING after ALTER EXTENSION UPDATE (add it to {script}): {k}")
        print(f"    fresh install: {fresh[k]}")
    for k in extra:
        print(f"EXTRA after ALTER EXTENSION UPDATE (drop it in {script}): {k}")
        print(f"    upgraded:      {up[k]}")
    for k in differ:
        print(f"DIFFERS (redefine it in {script}): {k}")
        print(f"    upgraded:      {up[k]}")
        print(f"    fresh install: {fresh[k]}")
    n = len(missing) + len(extra) + len(differ)
    if n:
        print(f"{n} objects differ ({len(missing)} missing, {len(extra)} extra, {len(differ)} different) "
              f"between the upgraded and the fresh install; {len(fresh)} objects in the fresh install")
        return 1
    print(f"the upgraded and the fresh install have the same {len(fresh)} objects, definitions and comments")
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:4]))
