//! ASF + AMC on arbitrary bytes: the input is split at the first NUL byte
//! into an ASF and an AMC (no NUL: the whole input is tried as both, with
//! the seed skeleton for the AMC). Then the whole load and the features.
#![no_main]

use libfuzzer_sys::fuzz_target;
use pgmotion_core::features::extract_poses;
use pgmotion_core::formats::{asf, load_asf_amc, LoadOptions};

const SKELETON: &[u8] = include_bytes!("../seeds/asf_amc/skeleton.asf");

fuzz_target!(|data: &[u8]| {
    let (asf_bytes, amc_bytes) = match data.iter().position(|&b| b == 0) {
        Some(i) => (&data[..i], &data[i + 1..]),
        None => (SKELETON, data),
    };
    if let Ok(skel) = asf::parse_asf(asf_bytes) {
        let _ = skel.rig();
        let _ = skel.fk_program();
        let _ = asf::parse_amc(&skel, amc_bytes);
    }
    let _ = asf::parse_asf(data);
    let opts = LoadOptions { file_name: Some("x_001_120.AMC".into()), ..LoadOptions::default() };
    if let Ok(clip) = load_asf_amc(asf_bytes, amc_bytes, &opts) {
        let poses = extract_poses(&clip.motion);
        assert_eq!(poses.len(), clip.info.frames);
    }
});
