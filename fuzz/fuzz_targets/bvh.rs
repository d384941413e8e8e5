//! BVH: the parser, then the whole load (FK, mapping, up axis) and the
//! features, on arbitrary bytes. Any panic is a bug.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pgmotion_core::features::extract_poses;
use pgmotion_core::formats::{bvh, load_bvh, load_bvh_with_rig, LoadOptions};

fuzz_target!(|data: &[u8]| {
    if let Ok(f) = bvh::parse(data) {
        let _ = f.rig();
        let prog = f.fk_program();
        let all: Vec<usize> = (0..f.nodes.len()).collect();
        let mut out = Vec::new();
        let _ = prog.run(&f.values, f.frames.min(4), &all, &mut out);
    }
    if let Ok(clip) = load_bvh(data, &LoadOptions::default()) {
        let poses = extract_poses(&clip.motion);
        assert_eq!(poses.len(), clip.info.frames);
        let _ = clip.info.clone();
    }
    let _ = load_bvh_with_rig(data, &LoadOptions { frame_rate: Some(120.0), ..LoadOptions::default() });
});
