//! `motion_bvh_excerpt(bvh text|bytea, start_frame int, end_frame int) → text`:
//! frames `start_frame ..= end_frame` (1-based, inclusive, as `pose[]`
//! subscripts) of a BVH file as a valid BVH (same hierarchy and frame
//! time; see `pgmotion_core::excerpt`), so that a located interval opens in
//! any DCC tool.
//!
//! Both forms are SQL functions over `motion_bvh_excerpt_utf8(bytea, int,
//! int) → bytea`, the cut in UTF-8: the text form hands it the file in
//! UTF-8 (`convert_to`), and `convert_from` gives the excerpt back in the
//! database's encoding (LATIN1, SQL_ASCII, ...), or PostgreSQL's own error
//! for a character that encoding cannot hold.

use pgrx::prelude::*;
use pgrx::PgSqlErrorCode;

use pgmotion_core::excerpt::bvh_excerpt;
use pgmotion_core::formats::ErrorKind;

use crate::pose::raise;

fn excerpt(bytes: &[u8], start: i32, end: i32) -> Vec<u8> {
    if end < start {
        raise(
            PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE,
            format!("start_frame {start} is after end_frame {end}"),
        );
    }
    match bvh_excerpt(bytes, start as i64, end as i64) {
        Ok(out) => match std::str::from_utf8(&out) {
            Ok(_) => out,
            Err(_) => raise(
                PgSqlErrorCode::ERRCODE_CHARACTER_NOT_IN_REPERTOIRE,
                "the BVH file is not valid UTF-8 (joint names?), so its excerpt cannot be text",
            ),
        },
        Err(e) if e.line.is_none() && e.kind == ErrorKind::Syntax && e.message.contains("not within") => {
            raise(PgSqlErrorCode::ERRCODE_INVALID_PARAMETER_VALUE, e.message)
        }
        Err(e) => raise(PgSqlErrorCode::ERRCODE_DATA_EXCEPTION, format!("BVH: {e}")),
    }
}

/// Frames start_frame..end_frame of a BVH file (bytes), in UTF-8.
#[pg_extern(immutable, parallel_safe, strict)]
fn motion_bvh_excerpt_utf8(bvh: &[u8], start_frame: i32, end_frame: i32) -> Vec<u8> {
    excerpt(bvh, start_frame, end_frame)
}

pgrx::extension_sql!(
    r#"
CREATE FUNCTION motion_bvh_excerpt(bvh bytea, start_frame integer, end_frame integer) RETURNS text
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT pg_catalog.convert_from(@extschema@.motion_bvh_excerpt_utf8(bvh, start_frame, end_frame), 'UTF8') $$;
CREATE FUNCTION motion_bvh_excerpt(bvh text, start_frame integer, end_frame integer) RETURNS text
    LANGUAGE sql IMMUTABLE STRICT PARALLEL SAFE SET search_path = pg_catalog, pg_temp
    AS $$ SELECT pg_catalog.convert_from(@extschema@.motion_bvh_excerpt_utf8(pg_catalog.convert_to(bvh, 'UTF8'),
                                                                            start_frame, end_frame), 'UTF8') $$;
"#,
    name = "motion_bvh_excerpt_sql",
    requires = [motion_bvh_excerpt_utf8]
);

#[cfg(any(test, feature = "pg_test"))]
#[pgrx::pg_schema]
mod tests {
    use pgmotion_core::canonical::CanonicalMotion;
    use pgmotion_core::formats::{load_bvh, LoadOptions};
    use pgrx::prelude::*;

    fn poses_sql(bvh: &str, start: i32, end: i32) -> Vec<i64> {
        Spi::get_one_with_args::<Vec<i64>>(
            "SELECT array_agg(p::bigint ORDER BY n) FROM unnest(motion_poses_from_bvh(motion_bvh_excerpt($1, $2, $3))) \
             WITH ORDINALITY AS u(p, n)",
            &[bvh.into(), start.into(), end.into()],
        )
        .unwrap()
        .unwrap()
    }

    /// The excerpt parses back to the frames it took: its poses are those
    /// of the source's frames start..end taken as a clip, and the whole
    /// range gives the source's own poses; text and bytea agree.
    #[pg_test]
    fn excerpt_parses_back_to_its_frames() {
        let c = pgmotion_synth::generate(11, pgmotion_synth::Action::Walk, 0);
        let clip = load_bvh(c.bvh.as_bytes(), &LoadOptions::default()).unwrap();
        let n = clip.motion.len() as i32;
        assert!(n > 60);
        for (s, e) in [(1, n), (20, 59), (n - 9, n), (5, 5)] {
            let taken = CanonicalMotion {
                frame_rate: clip.motion.frame_rate,
                frames: clip.motion.frames[s as usize - 1..e as usize].to_vec(),
            };
            let want: Vec<i64> = pgmotion_core::features::extract_poses(&taken)
                .into_iter()
                .map(|p| p.bits() as i64)
                .collect();
            assert_eq!(poses_sql(&c.bvh, s, e), want, "frames {s}..{e}");
            let same = Spi::get_one_with_args::<bool>(
                "SELECT motion_bvh_excerpt($1, $2, $3) = motion_bvh_excerpt(convert_to($1, 'UTF8'), $2, $3)",
                &[c.bvh.as_str().into(), s.into(), e.into()],
            )
            .unwrap();
            assert_eq!(same, Some(true));
        }
        let whole = Spi::get_one_with_args::<bool>(
            "SELECT motion_poses_from_bvh(motion_bvh_excerpt($1, 1, $2)) = motion_poses_from_bvh($1)",
            &[c.bvh.as_str().into(), n.into()],
        )
        .unwrap();
        assert_eq!(whole, Some(true));
        let frames = Spi::get_one_with_args::<i32>(
            "SELECT (motion_clip_info(motion_bvh_excerpt($1, 3, 12))).frames",
            &[c.bvh.as_str().into()],
        );
        assert_eq!(frames.unwrap(), Some(10));
    }

    const SMALL: &str = "HIERARCHY\nROOT hips\n{\n OFFSET 0 0 0\n CHANNELS 3 Xposition Yposition Zposition\n \
                         End Site\n {\n  OFFSET 0 1 0\n }\n}\nMOTION\nFrames: 3\nFrame Time: 0.1\n1 2 3\n4 5 6\n7 8 9\n";

    #[pg_test]
    fn small_excerpt_is_the_rows() {
        let out = Spi::get_one_with_args::<String>("SELECT motion_bvh_excerpt($1, 2, 3)", &[SMALL.into()])
            .unwrap()
            .unwrap();
        assert!(
            out.ends_with("MOTION\nFrames: 2\nFrame Time: 0.1\n4 5 6\n7 8 9\n"),
            "{out}"
        );
        assert!(out.starts_with("HIERARCHY\nROOT hips\n{"), "{out}");
    }

    #[pg_test(error = "start_frame 5 is after end_frame 4")]
    fn start_after_end_is_an_error() {
        Spi::get_one_with_args::<String>("SELECT motion_bvh_excerpt($1, 5, 4)", &[SMALL.into()]).unwrap();
    }

    #[pg_test(error = "frames 1..4 are not within the clip's frames 1..3")]
    fn frames_out_of_range_are_an_error() {
        Spi::get_one_with_args::<String>("SELECT motion_bvh_excerpt($1, 1, 4)", &[SMALL.into()]).unwrap();
    }

    #[pg_test(error = "frames 0..2 are not within the clip's frames 1..3")]
    fn frame_zero_is_an_error() {
        Spi::get_one_with_args::<String>("SELECT motion_bvh_excerpt($1::bytea, 0, 2)", &[SMALL.into()]).unwrap();
    }
}
