//! `pgmotion render`: draws clips as strips of stick-figure key frames.
//!
//! ```text
//! pgmotion render clip.bvh --out clip.png                 # front and side views
//! pgmotion render take.amc --skeleton s.asf --out t.png --frames 10
//! pgmotion render --query clip.bvh --db URL --out results.png [--index NAME] [--top 5]
//! ```
//!
//! * **Single clip**: `--frames` key frames evenly spread over the clip, in
//!   two rows: the front view (the viewer faces the character, whose left is
//!   on the picture's right) and the side view from the character's right
//!   (the character faces right). The clip is turned so that the
//!   character's first-frame facing points at the viewer; each figure is
//!   centred on its own root, on a common ground line (the clip's lowest
//!   point) and a common scale. Canonical joints are drawn as a stick figure
//!   (left side blue, right side red, midline dark), with every bone of the
//!   file's own rig faint behind it.
//! * **Query**: the query's poses are computed here and sent to the
//!   database, `SELECT clip_id, score FROM motion_similar($1::pose[] [,
//!   index]) LIMIT top`; each result's `source_path`, `name` and `label` come
//!   from the indexed table (its columns as `pgmotion load` creates them:
//!   `id, name, label, source_path`), found from the index (`--index`, else
//!   the database's one `vocabtree` index) unless `--table` names it. The
//!   picture shows the query's band first, then one band per result with its
//!   rank, name, label and score (lower is better). A result whose file
//!   cannot be read is listed with the reason instead of a drawing.

use std::path::{Path, PathBuf};

use pgmotion_core::canonical::{Frame, Joint, Vec3};
use pgmotion_core::features::FeatureExtractor;
use pgmotion_core::formats::{load_path_with_rig, Clip, LoadOptions, RigMotion};
use pgmotion_core::geom::{norm, sub};
use pgmotion_core::skeleton::SkeletonMapping;
use plotters::prelude::*;
use plotters::style::FontStyle;

/// Arguments of `pgmotion render`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// The clip to draw (.bvh or .amc).
    #[arg(required_unless_present = "query", conflicts_with = "query")]
    pub clip: Option<PathBuf>,
    /// Draw this clip beside its top results from the database.
    #[arg(long, requires = "db")]
    pub query: Option<PathBuf>,
    /// Output PNG file.
    #[arg(long)]
    pub out: PathBuf,
    /// Connection string for --query.
    #[arg(long)]
    pub db: Option<String>,
    /// The vocabtree index to search (default: the database's only one).
    #[arg(long)]
    pub index: Option<String>,
    /// The table holding the results' id, name, label and source_path
    /// (default: the index's table).
    #[arg(long)]
    pub table: Option<String>,
    /// Number of results to draw.
    #[arg(long, default_value_t = 5)]
    pub top: usize,
    /// Key frames per clip (default 8, or 6 with --query).
    #[arg(long)]
    pub frames: Option<usize>,
    /// ASF skeleton for an .amc clip.
    #[arg(long, value_name = "ASF")]
    pub skeleton: Option<PathBuf>,
    /// A skeleton mapping for the clip (JSON: canonical joint → rig joint);
    /// joints it leaves out follow the automatic rules.
    #[arg(long, value_name = "FILE.json")]
    pub mapping: Option<PathBuf>,
    /// Title (default: the file name).
    #[arg(long)]
    pub title: Option<String>,
    /// Only frames START:END (1-based, inclusive, as pose[] subscripts),
    /// e.g. an interval motion_locate returned.
    #[arg(long, value_name = "START:END", conflicts_with = "query")]
    pub range: Option<String>,
}

/// Parses `START:END` (1-based, inclusive) against a clip of `frames`
/// frames into a 0-based inclusive range.
fn parse_range(text: &str, frames: usize) -> Result<(usize, usize), String> {
    let bad = || format!("--range {text:?}: expected START:END, frames from 1");
    let (a, b) = text.split_once(':').ok_or_else(bad)?;
    let a: usize = a.trim().parse().map_err(|_| bad())?;
    let b: usize = b.trim().parse().map_err(|_| bad())?;
    if a == 0 || a > b || b > frames {
        return Err(format!(
            "--range {a}:{b} is not within the clip's frames 1..{frames} (start ≤ end)"
        ));
    }
    Ok((a - 1, b - 1))
}

/// Runs `pgmotion render`.
pub fn run(args: Args) -> Result<(), String> {
    register_font()?;
    if let Some(q) = &args.query {
        return run_query(&args, q);
    }
    let path = args.clip.as_ref().ok_or("a clip or --query is needed")?;
    let (clip, rig) = load(path, args.skeleton.as_deref(), args.mapping.as_deref())?;
    let title = args.title.clone().unwrap_or_else(|| file_name(path));
    let range = match &args.range {
        Some(r) => parse_range(r, clip.motion.len())?,
        None => (0, clip.motion.len().saturating_sub(1)),
    };
    let caption = format!(
        "{} frames at {} Hz, {} rig ({} points){}",
        clip.info.frames,
        clip.info.frame_rate,
        clip.info.mapping,
        rig.rig.points.len(),
        match &args.range {
            Some(_) => format!("; frames {}..{}", range.0 + 1, range.1 + 1),
            None => String::new(),
        }
    );
    let band = Band {
        title,
        caption,
        figure: Some(Strip::within(&clip, &rig, args.frames.unwrap_or(8).max(1), range)),
        note: None,
    };
    draw(&args.out, &[band], Cell { w: 150, h: 220 })?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}

fn file_name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| p.display().to_string())
}

fn register_font() -> Result<(), String> {
    plotters::style::register_font("sans-serif", FontStyle::Normal, epaint_default_fonts::UBUNTU_LIGHT)
        .map_err(|_| "cannot load the built-in font".to_string())
}

/// Loads a clip with its rig positions; an AMC's ASF is `skeleton`, else
/// found next to it (see `pgmotion load`).
pub(crate) fn load(path: &Path, skeleton: Option<&Path>, mapping: Option<&Path>) -> Result<(Clip, RigMotion), String> {
    let is_amc = path.extension().map(|e| e.eq_ignore_ascii_case("amc")).unwrap_or(false);
    let skel = match (skeleton, is_amc) {
        (Some(s), _) => Some(s.to_path_buf()),
        (None, true) => Some(
            crate::load::asf_near(path)
                .ok_or_else(|| format!("{}: no ASF skeleton found (pass --skeleton)", path.display()))?,
        ),
        _ => None,
    };
    let opts = LoadOptions {
        mapping: match mapping {
            Some(p) => Some(SkeletonMapping::from_path(p).map_err(|e| e.to_string())?),
            None => None,
        },
        ..LoadOptions::default()
    };
    load_path_with_rig(path, skel.as_deref(), &opts).map_err(|e| e.to_string())
}

/// One clip's key frames, turned to face the viewer.
struct Strip {
    /// (frame number, canonical joints, rig points) per key frame.
    keys: Vec<(usize, Frame, Vec<Vec3>)>,
    /// Rig bones (parent, child), zero-length ones left out.
    bones: Vec<(usize, usize)>,
    frame_rate: f64,
    /// Lowest y over the clip, and the tallest extent above it.
    ground: f64,
    height: f64,
}

impl Strip {
    fn new(clip: &Clip, rig: &RigMotion, k: usize) -> Strip {
        Strip::within(clip, rig, k, (0, clip.motion.len().saturating_sub(1)))
    }

    /// Key frames spread over frames `lo ..= hi` (0-based) only.
    fn within(clip: &Clip, rig: &RigMotion, k: usize, (lo, hi): (usize, usize)) -> Strip {
        let m = &clip.motion;
        let n = hi + 1 - lo;
        // Facing of frame 1: forward = left × up, left = lhip − rhip.
        let l = sub(m.at(0, Joint::LHip), m.at(0, Joint::RHip));
        let fwd = [-l[2], 0.0, l[0]];
        let theta = fwd[0].atan2(fwd[2]);
        let (s, c) = theta.sin_cos();
        let turn = |p: Vec3| [p[0] * c - p[2] * s, p[1], p[0] * s + p[2] * c];
        let mut ground = f64::INFINITY;
        let mut top = f64::NEG_INFINITY;
        for f in &m.frames {
            for p in f {
                ground = ground.min(p[1]);
                top = top.max(p[1]);
            }
        }
        let picks: Vec<usize> = if k == 1 || n == 1 {
            vec![lo]
        } else {
            (0..k.min(n)).map(|i| lo + i * (n - 1) / (k.min(n) - 1)).collect()
        };
        let keys = picks
            .into_iter()
            .map(|t| {
                let mut fr = m.frames[t];
                for p in fr.iter_mut() {
                    *p = turn(*p);
                }
                let pts = rig.frame(t).iter().map(|&p| turn(p)).collect();
                (t, fr, pts)
            })
            .collect();
        let bones = rig
            .rig
            .points
            .iter()
            .enumerate()
            .filter_map(|(i, p)| {
                let par = p.parent?;
                (norm(p.offset) > 0.0 || !p.end_site).then_some((par, i))
            })
            .collect();
        Strip {
            keys,
            bones,
            frame_rate: m.frame_rate,
            ground,
            height: (top - ground).max(1e-9),
        }
    }
}

/// What one band of the picture shows.
struct Band {
    title: String,
    caption: String,
    figure: Option<Strip>,
    /// Shown instead of a figure (e.g. why a result could not be drawn).
    note: Option<String>,
}

#[derive(Clone, Copy)]
struct Cell {
    w: i32,
    h: i32,
}

const LEFT: RGBColor = RGBColor(40, 90, 210);
const RIGHT: RGBColor = RGBColor(210, 50, 50);
const MID: RGBColor = RGBColor(40, 40, 40);
const FAINT: RGBColor = RGBColor(205, 205, 205);

/// Canonical bones: (from, to, side) with side −1 right, 0 mid, 1 left.
pub(crate) const STICK: [(Joint, Joint, i8); 21] = [
    (Joint::Root, Joint::Belly, 0),
    (Joint::Belly, Joint::Chest, 0),
    (Joint::Chest, Joint::Neck, 0),
    (Joint::Neck, Joint::Head, 0),
    (Joint::Head, Joint::HeadTop, 0),
    (Joint::Root, Joint::LHip, 1),
    (Joint::LHip, Joint::LKnee, 1),
    (Joint::LKnee, Joint::LAnkle, 1),
    (Joint::LAnkle, Joint::LToes, 1),
    (Joint::Root, Joint::RHip, -1),
    (Joint::RHip, Joint::RKnee, -1),
    (Joint::RKnee, Joint::RAnkle, -1),
    (Joint::RAnkle, Joint::RToes, -1),
    (Joint::Neck, Joint::LShoulder, 1),
    (Joint::LShoulder, Joint::LElbow, 1),
    (Joint::LElbow, Joint::LWrist, 1),
    (Joint::LWrist, Joint::LFingers, 1),
    (Joint::Neck, Joint::RShoulder, -1),
    (Joint::RShoulder, Joint::RElbow, -1),
    (Joint::RElbow, Joint::RWrist, -1),
    (Joint::RWrist, Joint::RFingers, -1),
];

const HEADER: i32 = 40;
const ROW_LABEL: i32 = 46;

fn draw(out: &Path, bands: &[Band], cell: Cell) -> Result<(), String> {
    let cols = bands
        .iter()
        .filter_map(|b| b.figure.as_ref().map(|f| f.keys.len()))
        .max()
        .unwrap_or(1) as i32;
    let band_h = |b: &Band| HEADER + if b.figure.is_some() { 2 * cell.h } else { 24 };
    let width = (ROW_LABEL + cols * cell.w + 10).max(420);
    let height: i32 = bands.iter().map(band_h).sum::<i32>() + 10;
    let root = BitMapBackend::new(out, (width as u32, height as u32)).into_drawing_area();
    let e = |x: DrawingAreaErrorKind<_>| format!("{}: {x}", out.display());
    root.fill(&WHITE).map_err(e)?;
    let title_font = ("sans-serif", 17).into_font().color(&BLACK);
    let small = ("sans-serif", 12).into_font().color(&RGBColor(90, 90, 90));
    let mut y0 = 5;
    for b in bands {
        root.draw(&Text::new(b.title.clone(), (8, y0 + 4), title_font.clone()))
            .map_err(e)?;
        root.draw(&Text::new(b.caption.clone(), (8, y0 + 24), small.clone()))
            .map_err(e)?;
        if let Some(note) = &b.note {
            root.draw(&Text::new(note.clone(), (ROW_LABEL, y0 + HEADER), small.clone()))
                .map_err(e)?;
        }
        if let Some(strip) = &b.figure {
            let top = y0 + HEADER;
            for (row, view) in [(0, "front"), (1, "side")] {
                let ry = top + row * cell.h;
                root.draw(&Text::new(view, (6, ry + cell.h / 2), small.clone()))
                    .map_err(e)?;
                for (col, key) in strip.keys.iter().enumerate() {
                    let cx = ROW_LABEL + col as i32 * cell.w;
                    draw_figure(&root, strip, key, row == 1, cx, ry, cell).map_err(e)?;
                    if row == 1 {
                        let label = format!("{:.2} s", key.0 as f64 / strip.frame_rate);
                        root.draw(&Text::new(
                            label,
                            (cx + cell.w / 2 - 16, ry + cell.h - 14),
                            small.clone(),
                        ))
                        .map_err(e)?;
                    }
                }
            }
        }
        y0 += band_h(b);
        root.draw(&PathElement::new(
            vec![(0, y0 - 2), (width, y0 - 2)],
            RGBColor(230, 230, 230),
        ))
        .map_err(e)?;
    }
    root.present().map_err(e)?;
    Ok(())
}

fn draw_figure<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    strip: &Strip,
    key: &(usize, Frame, Vec<Vec3>),
    side: bool,
    cx: i32,
    cy: i32,
    cell: Cell,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    let (_, fr, rig) = key;
    let scale = (cell.h as f64 - 36.0) / strip.height;
    let scale = scale.min((cell.w as f64 - 10.0) / strip.height * 1.2);
    let root = fr[Joint::Root.index()];
    let hx = |p: &Vec3| if side { p[2] - root[2] } else { p[0] - root[0] };
    let base = cy + cell.h - 22;
    let px = |p: &Vec3| -> (i32, i32) {
        (
            cx + cell.w / 2 + (hx(p) * scale).round() as i32,
            base - ((p[1] - strip.ground) * scale).round() as i32,
        )
    };
    // Ground line.
    area.draw(&PathElement::new(
        vec![(cx + 8, base), (cx + cell.w - 8, base)],
        RGBColor(170, 170, 170),
    ))?;
    for &(a, b) in &strip.bones {
        if let (Some(p), Some(q)) = (rig.get(a), rig.get(b)) {
            area.draw(&PathElement::new(vec![px(p), px(q)], FAINT.stroke_width(1)))?;
        }
    }
    // Far side first, so the near limbs are drawn on top (side view from the right).
    let mut order: Vec<&(Joint, Joint, i8)> = STICK.iter().collect();
    if side {
        order.sort_by_key(|&&(_, _, s)| -s);
    }
    for &&(a, b, s) in &order {
        let colour = match s {
            1 => LEFT,
            -1 => RIGHT,
            _ => MID,
        };
        area.draw(&PathElement::new(
            vec![px(&fr[a.index()]), px(&fr[b.index()])],
            colour.stroke_width(2),
        ))?;
    }
    // Head: a circle between head and head top.
    let h = fr[Joint::Head.index()];
    let t = fr[Joint::HeadTop.index()];
    let mid = [(h[0] + t[0]) / 2.0, (h[1] + t[1]) / 2.0, (h[2] + t[2]) / 2.0];
    let r = ((norm(sub(t, h)) / 2.0) * scale).round().max(2.0) as i32;
    area.draw(&Circle::new(px(&mid), r, MID.stroke_width(1)))?;
    Ok(())
}

// ---------------------------------------------------------------------------
// --query

fn run_query(args: &Args, query: &Path) -> Result<(), String> {
    let url = args.db.as_deref().ok_or("--query needs --db")?;
    let k = args.frames.unwrap_or(6).max(1);
    let (clip, rig) = load(query, args.skeleton.as_deref(), args.mapping.as_deref())?;
    let poses = FeatureExtractor::new().poses(&clip.motion);
    let text = crate::load::pose_array_text(&poses);
    let mut db = postgres::Client::connect(url, postgres::NoTls).map_err(|e| db_err("connecting", e))?;
    let (index, table) = find_index(&mut db, args.index.as_deref(), args.table.as_deref())?;
    let rows = db
        .query(
            "SELECT clip_id, score FROM motion_similar($1::text::pose[], $2::text::regclass) LIMIT $3",
            &[&text, &index, &(args.top as i64)],
        )
        .map_err(|e| db_err("motion_similar", e))?;
    let hits: Vec<(i64, f64)> = rows.iter().map(|r| (r.get(0), r.get(1))).collect();
    let ids: Vec<i64> = hits.iter().map(|h| h.0).collect();
    let info = db
        .query(
            &format!("SELECT id, name, label, source_path FROM {table} WHERE id = ANY($1)"),
            &[&ids],
        )
        .map_err(|e| db_err(&format!("reading {table}"), e))?;
    let mut bands = vec![Band {
        title: args
            .title
            .clone()
            .unwrap_or_else(|| format!("query: {}", file_name(query))),
        caption: format!(
            "{} frames at {} Hz; top {} of {index}",
            clip.info.frames,
            clip.info.frame_rate,
            hits.len()
        ),
        figure: Some(Strip::new(&clip, &rig, k)),
        note: None,
    }];
    for (rank, (id, score)) in hits.iter().enumerate() {
        let row = info.iter().find(|r| r.get::<_, i64>(0) == *id);
        let name: Option<String> = row.and_then(|r| r.get(1));
        let label: Option<String> = row.and_then(|r| r.get(2));
        let path: Option<String> = row.and_then(|r| r.get(3));
        let title = format!(
            "#{} {} ({}) score {:.4}",
            rank + 1,
            name.clone().unwrap_or_else(|| format!("clip {id}")),
            label.unwrap_or_else(|| "no label".into()),
            if score.abs() < 5e-5 { 0.0 } else { *score }
        );
        let (figure, caption, note) = match path.as_deref() {
            None => (
                None,
                format!("clip_id {id}"),
                Some("no source_path in the table".to_string()),
            ),
            Some(p) => match load(Path::new(p), None, None) {
                Ok((c, r)) => (Some(Strip::new(&c, &r, k)), format!("clip_id {id}, {p}"), None),
                Err(e) => (None, format!("clip_id {id}, {p}"), Some(format!("cannot draw: {e}"))),
            },
        };
        bands.push(Band {
            title,
            caption,
            figure,
            note,
        });
    }
    draw(&args.out, &bands, Cell { w: 110, h: 165 })?;
    eprintln!("wrote {} ({} results)", args.out.display(), hits.len());
    Ok(())
}

fn db_err(what: &str, e: postgres::Error) -> String {
    match e.as_db_error() {
        Some(d) => format!("{what}: {}", d.message()),
        None => format!("{what}: {e}"),
    }
}

/// The index to search and the table to read results from.
fn find_index(db: &mut postgres::Client, index: Option<&str>, table: Option<&str>) -> Result<(String, String), String> {
    let rows = match index {
        Some(i) => db
            .query(
                "SELECT i.indexrelid::regclass::text, i.indrelid::regclass::text FROM pg_index i \
                 WHERE i.indexrelid = $1::text::regclass",
                &[&i],
            )
            .map_err(|e| db_err(&format!("index {i}"), e))?,
        None => db
            .query(
                "SELECT i.indexrelid::regclass::text, i.indrelid::regclass::text FROM pg_index i \
                 JOIN pg_class c ON c.oid = i.indexrelid JOIN pg_am a ON a.oid = c.relam \
                 WHERE a.amname = 'vocabtree' ORDER BY 1",
                &[],
            )
            .map_err(|e| db_err("looking for vocabtree indexes", e))?,
    };
    match rows.len() {
        0 => Err(match index {
            Some(i) => format!("no index {i}"),
            None => "no vocabtree index in the database (CREATE INDEX … USING vocabtree (poses))".into(),
        }),
        1 => {
            let idx: String = rows[0].get(0);
            let tab: String = rows[0].get(1);
            Ok((idx, table.map(|t| t.to_string()).unwrap_or(tab)))
        }
        _ => {
            let names: Vec<String> = rows.iter().map(|r| r.get::<_, String>(0)).collect();
            Err(format!(
                "several vocabtree indexes ({}): choose one with --index",
                names.join(", ")
            ))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_a_synthetic_clip_to_png() {
        register_font().unwrap();
        let c = pgmotion_synth::generate(4, pgmotion_synth::Action::JumpingJack, 0);
        let (clip, rig) = pgmotion_core::formats::load_bvh_with_rig(c.bvh.as_bytes(), &LoadOptions::default()).unwrap();
        let dir = std::env::temp_dir().join(format!("pgmotion-render-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let out = dir.join("jj.png");
        let strip = Strip::new(&clip, &rig, 7);
        assert_eq!(strip.keys.len(), 7);
        assert_eq!(strip.keys[0].0, 0);
        assert_eq!(strip.keys[6].0, clip.motion.len() - 1);
        // Turned to face the viewer: forward = left × up is +Z.
        let f = &strip.keys[0].1;
        let l = sub(f[Joint::LHip.index()], f[Joint::RHip.index()]);
        assert!(l[0] > 0.0 && l[2].abs() < 1e-6 * norm(l).max(1.0), "{l:?}");
        let bands = [
            Band {
                title: "t".into(),
                caption: "c".into(),
                figure: Some(strip),
                note: None,
            },
            Band {
                title: "missing".into(),
                caption: "c".into(),
                figure: None,
                note: Some("n".into()),
            },
        ];
        draw(&out, &bands, Cell { w: 100, h: 150 }).unwrap();
        let png = std::fs::read(&out).unwrap();
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        // Width and height in the IHDR chunk.
        let w = u32::from_be_bytes([png[16], png[17], png[18], png[19]]);
        let h = u32::from_be_bytes([png[20], png[21], png[22], png[23]]);
        assert_eq!(w as i32, (ROW_LABEL + 7 * 100 + 10).max(420));
        assert_eq!(h as i32, HEADER + 300 + HEADER + 24 + 10);
        std::fs::remove_dir_all(&dir).ok();
    }

    #[test]
    fn range_picks_key_frames_inside_it() {
        let c = pgmotion_synth::generate(4, pgmotion_synth::Action::JumpingJack, 0);
        let (clip, rig) = pgmotion_core::formats::load_bvh_with_rig(c.bvh.as_bytes(), &LoadOptions::default()).unwrap();
        let n = clip.motion.len();
        let r = parse_range("11:40", n).unwrap();
        assert_eq!(r, (10, 39));
        let strip = Strip::within(&clip, &rig, 4, r);
        let keys: Vec<usize> = strip.keys.iter().map(|k| k.0).collect();
        assert_eq!(keys, vec![10, 19, 29, 39]);
        assert!(parse_range("0:5", n).is_err());
        assert!(parse_range("6:5", n).is_err());
        assert!(parse_range(&format!("1:{}", n + 1), n)
            .unwrap_err()
            .contains("not within"));
        assert!(parse_range("abc", n).is_err());
    }
}
