//! A motion synthesizer: labelled BVH clips of a parametric human skeleton,
//! for a demo corpus on machines without motion-capture data.
//!
//! Every clip is a standing adult performing one [`Action`] — walk, run,
//! hop (two-footed), squat, wave with the right or the left hand, kick with
//! the right or the left leg, bow, jumping jacks, punch, sit down — with its
//! own, seeded variation in
//!
//! * **body size**: stature 150–195 cm and ±5–10 % per segment group (legs,
//!   arms, torso, shoulder and hip width, feet);
//! * **speed** (×0.75–1.3 on every duration) and **amplitude** (×0.75–1.2 on
//!   the main joint excursions), plus per-clip style (arm swing, elbow bend,
//!   lean, bow depth, arm carriage) and variants (strolls, walks that stop,
//!   jogs, hops with hands on the hips or long forward hops, half jacks,
//!   straight-arm waves, one-handed jabs, low guards), and with
//!   probability 0.45 a side gesture of a free arm (hand to the face, hand
//!   on the hip, pointing);
//! * **facing direction** (any yaw; walks and runs also curve, up to 15°/s);
//! * **timing**: the start phase of cyclic actions, idle lead-in and
//!   lead-out around discrete ones, the number of repetitions, and the clip
//!   length (about 2–6 s);
//! * **frame rate** (30 or 60 Hz) and **noise**: every joint angle gets a
//!   slow random drift (two sinusoids at 0.15–1.2 Hz, a per-clip scale of
//!   0.5–3.5°, a quarter of it on the legs and half on the spine) and a
//!   small per-frame jitter.
//!
//! Output is BVH text (Y up, character facing +Z at yaw 0, left at +X, cm),
//! so a synthetic clip goes through exactly the parser, forward kinematics
//! and skeleton mapping of real files ([`pgmotion_core::formats::load_bvh`]). The
//! rig uses the common names `Hips, Spine, Spine1, Neck, Head,
//! LeftShoulder, LeftArm, LeftForeArm, LeftHand, LeftUpLeg, LeftLeg,
//! LeftFoot, LeftToeBase` (and `Right…`), with End Sites for the head top,
//! the finger tips and the toe tips; it maps with the `generic-bvh` rules.
//!
//! Feet stay on the ground: each frame the root is lifted so that the
//! lowest foot point touches the floor (y = 0), and moved horizontally so
//! that the supporting foot does not slide; in flight (hop, run, jumping
//! jacks) the root follows a ballistic lift and carries its velocity.
//!
//! Deterministic: a clip depends only on (seed, action, index within the
//! action), through a small splitmix64 generator; [`corpus`] with more
//! clips per action keeps the earlier ones unchanged.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::Path;

use pgmotion_core::geom::{add, mat_mul as mul, mat_vec as apply, Mat3, Vec3};

/// The actions the synthesizer performs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Action {
    Walk,
    Run,
    Hop,
    Squat,
    WaveRight,
    WaveLeft,
    KickRight,
    KickLeft,
    Bow,
    JumpingJack,
    Punch,
    Sit,
}

impl Action {
    /// All actions, in label order of the corpus.
    pub const ALL: [Action; 12] = [
        Action::Walk,
        Action::Run,
        Action::Hop,
        Action::Squat,
        Action::WaveRight,
        Action::WaveLeft,
        Action::KickRight,
        Action::KickLeft,
        Action::Bow,
        Action::JumpingJack,
        Action::Punch,
        Action::Sit,
    ];

    /// The label written to `labels.csv`.
    pub const fn label(self) -> &'static str {
        match self {
            Action::Walk => "walk",
            Action::Run => "run",
            Action::Hop => "hop",
            Action::Squat => "squat",
            Action::WaveRight => "wave_right",
            Action::WaveLeft => "wave_left",
            Action::KickRight => "kick_right",
            Action::KickLeft => "kick_left",
            Action::Bow => "bow",
            Action::JumpingJack => "jumping_jack",
            Action::Punch => "punch",
            Action::Sit => "sit",
        }
    }

    /// The action with this label.
    pub fn from_label(label: &str) -> Option<Action> {
        Action::ALL.iter().copied().find(|a| a.label() == label)
    }
}

/// What to synthesize.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthConfig {
    /// The seed; the same seed gives byte-identical clips.
    pub seed: u64,
    /// Clips per action.
    pub per_action: usize,
    /// The actions (default: all).
    pub actions: Vec<Action>,
}

impl Default for SynthConfig {
    fn default() -> Self {
        SynthConfig {
            seed: 1,
            per_action: 10,
            actions: Action::ALL.to_vec(),
        }
    }
}

/// The parameters a clip was drawn with.
#[derive(Debug, Clone, PartialEq)]
pub struct ClipParams {
    /// Stature in cm (before the per-segment factors).
    pub height_cm: f64,
    /// Speed factor (durations are divided by it).
    pub speed: f64,
    /// Amplitude factor on the main joint excursions.
    pub amplitude: f64,
    /// Initial facing direction, degrees about +Y (0 = facing +Z).
    pub facing_deg: f64,
    /// Start phase of a cyclic action in [0, 1), or the idle lead-in in
    /// seconds of a discrete one.
    pub start: f64,
    /// Noise scale in degrees.
    pub noise_deg: f64,
    /// Frames per second.
    pub frame_rate: f64,
    /// Number of frames.
    pub frames: usize,
}

/// One synthesized clip.
#[derive(Debug, Clone, PartialEq)]
pub struct SynthClip {
    /// File name, `<label>_<NNN>.bvh`.
    pub file_name: String,
    /// The action performed.
    pub action: Action,
    /// The drawn parameters.
    pub params: ClipParams,
    /// The BVH text.
    pub bvh: String,
}

impl SynthClip {
    /// The clip's label.
    pub fn label(&self) -> &'static str {
        self.action.label()
    }
}

/// Every clip of the configuration: for each action in order, `per_action`
/// clips.
pub fn corpus(cfg: &SynthConfig) -> Vec<SynthClip> {
    let mut out = Vec::with_capacity(cfg.actions.len() * cfg.per_action);
    for &a in &cfg.actions {
        for i in 0..cfg.per_action {
            out.push(generate(cfg.seed, a, i));
        }
    }
    out
}

/// Writes the corpus to `dir` (created if missing): one `<label>_<NNN>.bvh`
/// per clip, `labels.csv` (`file,label`) and `meta.csv` (the drawn
/// parameters). Returns the clips written.
pub fn write_corpus(dir: &Path, cfg: &SynthConfig) -> std::io::Result<Vec<SynthClip>> {
    std::fs::create_dir_all(dir)?;
    let clips = corpus(cfg);
    let mut labels = String::from("file,label\n");
    let mut meta = String::from("file,label,height_cm,speed,amplitude,facing_deg,start,noise_deg,frame_rate,frames\n");
    for c in &clips {
        std::fs::write(dir.join(&c.file_name), c.bvh.as_bytes())?;
        let _ = writeln!(labels, "{},{}", c.file_name, c.label());
        let p = &c.params;
        let _ = writeln!(
            meta,
            "{},{},{:.1},{:.3},{:.3},{:.1},{:.3},{:.2},{},{}",
            c.file_name,
            c.label(),
            p.height_cm,
            p.speed,
            p.amplitude,
            p.facing_deg,
            p.start,
            p.noise_deg,
            p.frame_rate,
            p.frames
        );
    }
    std::fs::write(dir.join("labels.csv"), labels)?;
    std::fs::write(dir.join("meta.csv"), meta)?;
    Ok(clips)
}

// ---------------------------------------------------------------------------
// Random numbers

/// splitmix64: a tiny, good-enough generator for clip parameters.
#[derive(Debug, Clone)]
pub struct Rng(u64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }

    /// Uniform integer in [lo, hi].
    pub fn int(&mut self, lo: usize, hi: usize) -> usize {
        lo + (self.next_u64() % (hi - lo + 1) as u64) as usize
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }
}

// ---------------------------------------------------------------------------
// The rig

const HIPS: usize = 0;
const SPINE: usize = 1;
const SPINE1: usize = 2;
const NECK: usize = 3;
const HEAD: usize = 4;
/// Shoulder (clavicle), arm, forearm, hand of the left side; right is +4.
const L_CLAV: usize = 5;
const R_CLAV: usize = 9;
/// Up-leg, leg, foot, toe base of the left side; right is +4.
const L_UPLEG: usize = 13;
const R_UPLEG: usize = 17;
const JOINTS: usize = 21;

const NAMES: [&str; JOINTS] = [
    "Hips",
    "Spine",
    "Spine1",
    "Neck",
    "Head",
    "LeftShoulder",
    "LeftArm",
    "LeftForeArm",
    "LeftHand",
    "RightShoulder",
    "RightArm",
    "RightForeArm",
    "RightHand",
    "LeftUpLeg",
    "LeftLeg",
    "LeftFoot",
    "LeftToeBase",
    "RightUpLeg",
    "RightLeg",
    "RightFoot",
    "RightToeBase",
];

const PARENT: [usize; JOINTS] = [
    usize::MAX,
    HIPS,
    SPINE,
    SPINE1,
    NECK,
    SPINE1,
    L_CLAV,
    L_CLAV + 1,
    L_CLAV + 2,
    SPINE1,
    R_CLAV,
    R_CLAV + 1,
    R_CLAV + 2,
    HIPS,
    L_UPLEG,
    L_UPLEG + 1,
    L_UPLEG + 2,
    HIPS,
    R_UPLEG,
    R_UPLEG + 1,
    R_UPLEG + 2,
];

type V3 = Vec3;
type M3 = Mat3;

/// Bone offsets (cm) of one body, and the End Sites.
#[derive(Debug, Clone)]
struct Body {
    offset: [V3; JOINTS],
    /// (parent joint, offset) of the End Sites: head top, finger tips, toe tips.
    ends: [(usize, V3); 5],
}

impl Body {
    fn draw(rng: &mut Rng, height: f64) -> Body {
        let h = height;
        let legs = rng.range(0.95, 1.05);
        let arms = rng.range(0.94, 1.06);
        let torso = rng.range(0.95, 1.05);
        let shoulders = rng.range(0.92, 1.08);
        let hips = rng.range(0.9, 1.1);
        let feet = rng.range(0.92, 1.08);
        let head = rng.range(0.94, 1.06);
        let mut o = [[0.0; 3]; JOINTS];
        o[SPINE] = [0.0, 0.06 * h * torso, -0.005 * h];
        o[SPINE1] = [0.0, 0.11 * h * torso, 0.0];
        o[NECK] = [0.0, 0.12 * h * torso, 0.005 * h];
        o[HEAD] = [0.0, 0.06 * h * head, 0.01 * h];
        for (c, s) in [(L_CLAV, 1.0), (R_CLAV, -1.0)] {
            o[c] = [s * 0.015 * h * shoulders, 0.10 * h * torso, 0.0];
            o[c + 1] = [s * 0.105 * h * shoulders, 0.0, 0.0];
            o[c + 2] = [0.0, -0.17 * h * arms, 0.0];
            o[c + 3] = [0.0, -0.15 * h * arms, 0.0];
        }
        for (u, s) in [(L_UPLEG, 1.0), (R_UPLEG, -1.0)] {
            o[u] = [s * 0.055 * h * hips, -0.03 * h, 0.0];
            o[u + 1] = [0.0, -0.245 * h * legs, 0.0];
            o[u + 2] = [0.0, -0.245 * h * legs, 0.0];
            o[u + 3] = [0.0, -0.035 * h * feet, 0.09 * h * feet];
        }
        let ends = [
            (HEAD, [0.0, 0.09 * h * head, 0.0]),
            (L_CLAV + 3, [0.0, -0.075 * h * arms, 0.0]),
            (R_CLAV + 3, [0.0, -0.075 * h * arms, 0.0]),
            (L_UPLEG + 3, [0.0, 0.0, 0.05 * h * feet]),
            (R_UPLEG + 3, [0.0, 0.0, 0.05 * h * feet]),
        ];
        Body { offset: o, ends }
    }
}

fn rx(a: f64) -> M3 {
    let (s, c) = a.to_radians().sin_cos();
    [[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]]
}
fn ry(a: f64) -> M3 {
    let (s, c) = a.to_radians().sin_cos();
    [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
}
fn rz(a: f64) -> M3 {
    let (s, c) = a.to_radians().sin_cos();
    [[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]
}
/// Channel values of one frame: the root's (yaw, pitch, roll) in BVH
/// order `Yrotation Xrotation Zrotation`, every other joint's (z, x, y) in
/// order `Zrotation Xrotation Yrotation`, all in degrees.
type Angles = [[f64; 3]; JOINTS];

fn local_rotation(j: usize, a: &[f64; 3]) -> M3 {
    if j == HIPS {
        mul(&mul(&ry(a[0]), &rx(a[1])), &rz(a[2]))
    } else {
        mul(&mul(&rz(a[0]), &rx(a[1])), &ry(a[2]))
    }
}

/// World positions of the joints and End Sites with the root at the origin.
fn fk(body: &Body, ang: &Angles) -> ([V3; JOINTS], [V3; 5]) {
    let mut rot = [[[0.0; 3]; 3]; JOINTS];
    let mut pos = [[0.0; 3]; JOINTS];
    for j in 0..JOINTS {
        let l = local_rotation(j, &ang[j]);
        if j == HIPS {
            rot[j] = l;
        } else {
            let p = PARENT[j];
            pos[j] = add(pos[p], apply(&rot[p], &body.offset[j]));
            rot[j] = mul(&rot[p], &l);
        }
    }
    let mut ends = [[0.0; 3]; 5];
    for (k, (p, off)) in body.ends.iter().enumerate() {
        ends[k] = add(pos[*p], apply(&rot[*p], off));
    }
    (pos, ends)
}

// ---------------------------------------------------------------------------
// Semantic pose of one frame

#[derive(Debug, Clone, Copy, Default)]
struct Leg {
    /// Hip flexion relative to the pelvis (thigh forward), degrees.
    flex: f64,
    /// Hip abduction (thigh outward).
    abd: f64,
    /// Hip rotation (toes outward).
    twist: f64,
    /// Knee flexion.
    knee: f64,
    /// Foot pitch relative to the pelvis-level ground (+ toes down); 0 flat.
    foot: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Arm {
    /// Clavicle elevation.
    clav: f64,
    /// Shoulder flexion (arm forward).
    flex: f64,
    /// Shoulder abduction (arm sideways up).
    abd: f64,
    /// Elbow flexion (forearm forward of a hanging arm).
    elbow: f64,
    /// Elbow bend in the frontal plane toward the midline (waving).
    elbow_side: f64,
}

#[derive(Debug, Clone, Copy, Default)]
struct Pose {
    pelvis_pitch: f64,
    pelvis_yaw: f64,
    pelvis_roll: f64,
    spine_bend: f64,
    spine_twist: f64,
    spine_side: f64,
    neck_bend: f64,
    head_bend: f64,
    head_turn: f64,
    /// [left, right].
    legs: [Leg; 2],
    /// [left, right].
    arms: [Arm; 2],
    /// Height of the feet's lowest point above the floor, in statures; > 0 is flight.
    lift: f64,
    /// Horizontal speed in flight along the facing direction (statures/s);
    /// `None` keeps the velocity of the last frames on the ground.
    fly: Option<f64>,
}

const L: usize = 0;
const R: usize = 1;

fn idle(t: f64, sway: f64) -> Pose {
    let mut p = Pose::default();
    for s in [L, R] {
        p.arms[s] = Arm {
            clav: 0.0,
            flex: 3.0,
            abd: 6.0,
            elbow: 10.0,
            elbow_side: 0.0,
        };
        p.legs[s] = Leg {
            flex: 2.0,
            abd: 2.0,
            twist: 6.0,
            knee: 4.0,
            foot: 0.0,
        };
    }
    p.spine_bend = 1.5 * (2.0 * PI * 0.23 * t + sway).sin();
    p.pelvis_roll = 1.5 * (2.0 * PI * 0.13 * t + 2.0 * sway).sin();
    p
}

/// `a` blended toward `b` by `w` in [0, 1].
fn lerp_pose(a: &Pose, b: &Pose, w: f64) -> Pose {
    let m = |x: f64, y: f64| x + (y - x) * w;
    let leg = |x: &Leg, y: &Leg| Leg {
        flex: m(x.flex, y.flex),
        abd: m(x.abd, y.abd),
        twist: m(x.twist, y.twist),
        knee: m(x.knee, y.knee),
        foot: m(x.foot, y.foot),
    };
    let arm = |x: &Arm, y: &Arm| Arm {
        clav: m(x.clav, y.clav),
        flex: m(x.flex, y.flex),
        abd: m(x.abd, y.abd),
        elbow: m(x.elbow, y.elbow),
        elbow_side: m(x.elbow_side, y.elbow_side),
    };
    Pose {
        pelvis_pitch: m(a.pelvis_pitch, b.pelvis_pitch),
        pelvis_yaw: m(a.pelvis_yaw, b.pelvis_yaw),
        pelvis_roll: m(a.pelvis_roll, b.pelvis_roll),
        spine_bend: m(a.spine_bend, b.spine_bend),
        spine_twist: m(a.spine_twist, b.spine_twist),
        spine_side: m(a.spine_side, b.spine_side),
        neck_bend: m(a.neck_bend, b.neck_bend),
        head_bend: m(a.head_bend, b.head_bend),
        head_turn: m(a.head_turn, b.head_turn),
        legs: [leg(&a.legs[0], &b.legs[0]), leg(&a.legs[1], &b.legs[1])],
        arms: [arm(&a.arms[0], &b.arms[0]), arm(&a.arms[1], &b.arms[1])],
        lift: m(a.lift, b.lift),
        fly: if w < 0.5 { a.fly } else { b.fly },
    }
}

fn pos(x: f64) -> f64 {
    x.max(0.0)
}

/// Smooth step from 0 at `u <= 0` to 1 at `u >= 1`.
fn ss(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Piecewise smooth-step interpolation through `(time, value)` keys
/// (sorted by time), constant outside them.
fn keys(t: f64, k: &[(f64, f64)]) -> f64 {
    if k.is_empty() {
        return 0.0;
    }
    if t <= k[0].0 {
        return k[0].1;
    }
    for w in k.windows(2) {
        let ((t0, v0), (t1, v1)) = (w[0], w[1]);
        if t <= t1 {
            let u = if t1 > t0 { (t - t0) / (t1 - t0) } else { 1.0 };
            return v0 + (v1 - v0) * ss(u);
        }
    }
    k[k.len() - 1].1
}

/// The per-clip choices an action's motion depends on.
#[derive(Debug, Clone)]
struct Plan {
    action: Action,
    /// Speed and amplitude factors.
    speed: f64,
    amp: f64,
    /// Cyclic: start phase in cycles; discrete: idle lead-in, seconds.
    start: f64,
    /// Discrete: (start time, side) of each repetition.
    reps: Vec<(f64, usize)>,
    /// Action-specific style numbers in [0, 1).
    style: [f64; 6],
    /// Duration of the whole clip, seconds.
    length: f64,
    /// Discrete: duration of the action part (without lead-in and lead-out).
    action_len: f64,
    /// Phase offset of the idle sway.
    sway: f64,
    /// A side gesture of a free arm: (start, duration, side, kind).
    fidget: Option<(f64, f64, usize, usize)>,
}

fn cyclic(a: Action) -> bool {
    matches!(
        a,
        Action::Walk | Action::Run | Action::Hop | Action::Squat | Action::JumpingJack
    )
}

impl Plan {
    fn draw(rng: &mut Rng, action: Action) -> Plan {
        let speed = rng.range(0.75, 1.3);
        let amp = rng.range(0.75, 1.2);
        let style = [rng.unit(), rng.unit(), rng.unit(), rng.unit(), rng.unit(), rng.unit()];
        let sway = rng.range(0.0, 2.0 * PI);
        if cyclic(action) {
            let start = rng.unit();
            let length = rng.range(2.5, 5.5);
            let fidget = Plan::draw_fidget(rng, action, length);
            return Plan {
                action,
                speed,
                amp,
                start,
                reps: Vec::new(),
                style,
                length,
                action_len: length,
                sway,
                fidget,
            };
        }
        let lead = rng.range(0.2, 1.6);
        let mut reps = Vec::new();
        let mut t = lead;
        let side0 = rng.int(0, 1);
        let (n, dur): (usize, f64) = match action {
            Action::WaveRight | Action::WaveLeft => (1, 0.0),
            Action::KickRight | Action::KickLeft => (rng.int(1, 2), 1.15),
            Action::Bow => (1, 0.0),
            Action::Punch => (rng.int(3, 7), 0.0),
            Action::Sit => (1, 0.0),
            _ => (1, 0.0),
        };
        let mut length;
        match action {
            Action::WaveRight | Action::WaveLeft => {
                // raise, waves, lower
                let waves = rng.int(2, 5) as f64;
                length = (0.6 + waves * 0.5 + 0.6) / speed;
                reps.push((t, if action == Action::WaveRight { R } else { L }));
            }
            Action::KickRight | Action::KickLeft => {
                let side = if action == Action::KickRight { R } else { L };
                for _ in 0..n {
                    reps.push((t, side));
                    t += dur / speed + rng.range(0.2, 0.6);
                }
                length = t - lead;
            }
            Action::Bow => {
                reps.push((t, 0));
                length = (rng.range(0.7, 1.2) + rng.range(0.3, 1.0) + rng.range(0.7, 1.1)) / speed;
            }
            Action::Punch => {
                // A third of the clips jab with one hand only.
                let one_hand = style[4] < 0.3;
                let mut side = side0;
                for _ in 0..n {
                    reps.push((t, side));
                    if !one_hand {
                        side = 1 - side;
                    }
                    t += rng.range(0.45, 0.8) / speed;
                }
                length = t - lead + 0.2;
            }
            Action::Sit => {
                reps.push((t, 0));
                let down = 1.2 / speed;
                let hold = rng.range(0.8, 2.0);
                let rise = if style[3] < 0.5 { 1.1 / speed } else { 0.0 };
                length = down + hold + rise;
            }
            _ => length = 1.0,
        }
        let action_len = length;
        length += lead + rng.range(0.2, 1.6);
        let fidget = Plan::draw_fidget(rng, action, length);
        Plan {
            action,
            speed,
            amp,
            start: lead,
            reps,
            style,
            length,
            action_len,
            sway,
            fidget,
        }
    }

    /// With probability 0.35, a gesture of an arm the action leaves free:
    /// hand to the face, hand on the hip or pointing forward.
    fn draw_fidget(rng: &mut Rng, action: Action, length: f64) -> Option<(f64, f64, usize, usize)> {
        let (go, side, kind, dur) = (rng.chance(0.45), rng.int(0, 1), rng.int(0, 2), rng.range(0.8, 1.6));
        let start = rng.range(0.0, (length - dur).max(0.0));
        let side = match action {
            Action::Punch | Action::JumpingJack | Action::Hop => return None,
            Action::WaveRight => L,
            Action::WaveLeft => R,
            _ => side,
        };
        go.then_some((start, dur, side, kind))
    }

    /// The action's pose with the side gesture blended in.
    fn pose_at(&self, t: f64) -> Pose {
        let mut p = self.pose(t);
        if let Some((t0, d, side, kind)) = self.fidget {
            let e = ss((t - t0) / 0.35) * (1.0 - ss((t - (t0 + d - 0.35)) / 0.35));
            if e > 0.0 {
                let target = match kind {
                    0 => Arm {
                        clav: 5.0,
                        flex: 55.0,
                        abd: 25.0,
                        elbow: 128.0,
                        elbow_side: 0.0,
                    },
                    1 => Arm {
                        clav: 0.0,
                        flex: -8.0,
                        abd: 38.0,
                        elbow: 100.0,
                        elbow_side: 0.0,
                    },
                    _ => Arm {
                        clav: 4.0,
                        flex: 80.0,
                        abd: 5.0,
                        elbow: 10.0,
                        elbow_side: 0.0,
                    },
                };
                let a = &mut p.arms[side];
                let mix = |x: f64, y: f64| x + (y - x) * e;
                *a = Arm {
                    clav: mix(a.clav, target.clav),
                    flex: mix(a.flex, target.flex),
                    abd: mix(a.abd, target.abd),
                    elbow: mix(a.elbow, target.elbow),
                    elbow_side: mix(a.elbow_side, target.elbow_side),
                };
            }
        }
        p
    }

    fn pose(&self, t: f64) -> Pose {
        let a = self.amp;
        let sp = self.speed;
        let st = &self.style;
        match self.action {
            Action::Walk => {
                // Variants: a slow stroll, a walk that stops, a plain walk.
                let stroll = st[4] < 0.25;
                let stops = (0.25..0.5).contains(&st[4]);
                let (cadence, a) = if stroll { (0.65, a * 0.8) } else { (0.9, a) };
                let phi = 2.0 * PI * (self.start + t * cadence * sp);
                let mut p = idle(t, self.sway);
                let swing = if st[3] < 0.2 { 3.0 } else { 12.0 + 14.0 * st[0] };
                for s in [L, R] {
                    let ph = if s == R { phi } else { phi + PI };
                    let (sn, cs) = ph.sin_cos();
                    p.legs[s] = Leg {
                        flex: a * (5.0 + 18.0 * sn),
                        abd: 2.0,
                        twist: 5.0,
                        knee: 5.0 + a * 55.0 * pos(cs).powf(1.5) + 8.0 * pos(sn - 0.5),
                        foot: -6.0 * sn + 10.0 * pos(-sn) * pos(cs),
                    };
                    p.arms[s] = Arm {
                        clav: 0.0,
                        flex: a * swing * (-sn) + 3.0,
                        abd: 7.0,
                        elbow: 10.0 + 10.0 * st[1] + 14.0 * pos(-sn),
                        elbow_side: 0.0,
                    };
                }
                p.pelvis_yaw = 5.0 * a * phi.sin();
                p.spine_twist = -6.0 * a * phi.sin();
                p.pelvis_roll = 3.0 * (2.0 * phi).cos();
                p.spine_bend = 2.0 + 5.0 * st[2];
                if stops {
                    let t_stop = self.length * (0.45 + 0.3 * st[5]);
                    p = lerp_pose(&p, &idle(t, self.sway), ss((t - t_stop) / 0.7));
                }
                p
            }
            Action::Run => {
                // A third of the runs are slow jogs.
                let jog = st[4] < 0.35;
                let (cadence, hip, swing_knee, bounce) = if jog {
                    (1.2, 0.6, 55.0, 0.015)
                } else {
                    (1.4, 1.0, 80.0, 0.035)
                };
                let phi = 2.0 * PI * (self.start + t * cadence * sp);
                let mut p = idle(t, self.sway);
                for s in [L, R] {
                    let ph = if s == R { phi } else { phi + PI };
                    let (sn, cs) = ph.sin_cos();
                    p.legs[s] = Leg {
                        flex: a * hip * (18.0 + 34.0 * sn),
                        abd: 3.0,
                        twist: 5.0,
                        knee: 20.0 + a * swing_knee * pos(cs).powf(1.2) + 15.0 * pos(sn),
                        foot: -5.0 * sn + 15.0 * pos(-sn),
                    };
                    p.arms[s] = Arm {
                        clav: 3.0,
                        flex: 10.0 + a * (28.0 + 10.0 * st[0]) * (-sn),
                        abd: 10.0,
                        elbow: 75.0 + 20.0 * st[1] + 10.0 * sn,
                        elbow_side: 0.0,
                    };
                }
                p.pelvis_yaw = 6.0 * a * phi.sin();
                p.spine_twist = -9.0 * a * phi.sin();
                p.spine_bend = 6.0 + 8.0 * st[2];
                p.lift = bounce * a * pos((2.0 * phi + PI).sin());
                p
            }
            Action::Hop => {
                let period = 0.75 / sp;
                let c = 0.5;
                let u = (self.start + t / period).rem_euclid(1.0);
                let mut p = idle(t, self.sway);
                // Variants: hands on the hips, long forward hops, free arms.
                let hands_on_hips = st[4] < 0.3;
                let travel = if (0.3..0.6).contains(&st[4]) {
                    0.25 + 0.2 * st[0]
                } else {
                    0.15 * st[0]
                }; // statures per hop
                let tf = (1.0 - c) * period;
                let (crouch, flight) = if u < c {
                    ((PI * u / c).sin(), -1.0)
                } else {
                    (0.0, (u - c) / (1.0 - c))
                };
                let push = if u < c { ss((u / c - 0.6) / 0.4) } else { 0.0 };
                for s in [L, R] {
                    p.legs[s] = Leg {
                        flex: 5.0 + a * 45.0 * crouch + if flight >= 0.0 { 12.0 } else { 0.0 },
                        abd: 3.0,
                        twist: 8.0,
                        knee: 8.0 + a * 55.0 * crouch + if flight >= 0.0 { 18.0 * (PI * flight).sin() } else { 0.0 },
                        foot: 25.0 * push + if flight >= 0.0 { 20.0 * (1.0 - flight) } else { 0.0 },
                    };
                    let arm_swing = if u < c {
                        -35.0 * crouch * (1.0 - push) + 60.0 * push
                    } else {
                        60.0 * (1.0 - flight)
                    };
                    p.arms[s] = if hands_on_hips {
                        Arm {
                            clav: 0.0,
                            flex: -8.0,
                            abd: 38.0,
                            elbow: 100.0,
                            elbow_side: 0.0,
                        }
                    } else {
                        Arm {
                            clav: 0.0,
                            flex: a * arm_swing * (0.6 + 0.4 * st[1]),
                            abd: 10.0,
                            elbow: 25.0,
                            elbow_side: 0.0,
                        }
                    };
                }
                p.pelvis_pitch = 15.0 * crouch;
                p.spine_bend = 10.0 * crouch;
                if flight >= 0.0 {
                    // Ballistic: h = g·T²/8 at the top, in statures (g = 981 cm/s²).
                    let hmax = 981.0 * tf * tf / 8.0 / 170.0;
                    p.lift = hmax * 4.0 * flight * (1.0 - flight);
                    p.fly = Some(travel / tf);
                }
                p
            }
            Action::Squat => {
                let u = self.start + t * sp / 2.6;
                let s = 0.5 - 0.5 * (2.0 * PI * u).cos();
                let mut p = idle(t, self.sway);
                let depth = a;
                let thigh = 85.0 * s * depth;
                let knee = 118.0 * s * depth;
                p.pelvis_pitch = 22.0 * s * depth;
                p.spine_bend = 15.0 * s;
                for side in [L, R] {
                    p.legs[side] = Leg {
                        flex: p.pelvis_pitch + thigh,
                        abd: 10.0 * s + 2.0,
                        twist: 10.0,
                        knee: 4.0 + knee,
                        foot: 0.0,
                    };
                    p.arms[side] = Arm {
                        clav: 0.0,
                        flex: 3.0 + (40.0 + 35.0 * st[0]) * s,
                        abd: 6.0,
                        elbow: 10.0 + 30.0 * st[1] * s,
                        elbow_side: 0.0,
                    };
                }
                p
            }
            Action::JumpingJack => {
                let period = 0.95 / sp;
                let u = (self.start + t / period).rem_euclid(1.0);
                let open = 0.5 - 0.5 * (2.0 * PI * u).cos();
                let v = (2.0 * u).rem_euclid(1.0);
                let half = period / 2.0;
                let mut p = idle(t, self.sway);
                let (flight, land) = if (0.3..0.7).contains(&v) {
                    ((v - 0.3) / 0.4, 0.0)
                } else {
                    let w = if v < 0.3 { v + 0.3 } else { v - 0.7 };
                    (-1.0, (PI * w / 0.6).sin())
                };
                for s in [L, R] {
                    p.legs[s] = Leg {
                        flex: 4.0,
                        abd: 3.0 + a * 20.0 * open,
                        twist: 10.0,
                        knee: 6.0 + 28.0 * land,
                        foot: if flight >= 0.0 { 15.0 } else { 0.0 },
                    };
                    p.arms[s] = Arm {
                        clav: 8.0 * open,
                        flex: 5.0,
                        abd: 8.0 + a.min(1.05) * if st[4] < 0.35 { 90.0 } else { 160.0 } * open,
                        elbow: 10.0 + 10.0 * st[0],
                        elbow_side: 0.0,
                    };
                }
                if flight >= 0.0 {
                    let tf = 0.4 * half;
                    let hmax = 981.0 * tf * tf / 8.0 / 170.0;
                    p.lift = hmax * 4.0 * flight * (1.0 - flight);
                    p.fly = Some(0.0);
                }
                p
            }
            Action::WaveRight | Action::WaveLeft => {
                let mut p = idle(t, self.sway);
                let (t0, side) = self.reps[0];
                let up = 0.6 / sp;
                let end = self.start + self.length_action();
                let down_start = end - 0.6 / sp;
                let r = ss((t - t0) / up) * (1.0 - ss((t - down_start) / (0.6 / sp)));
                let wave_t = (t - t0 - up).max(0.0);
                let w = if t > t0 + up && t < down_start {
                    (2.0 * PI * wave_t * sp / 0.5).sin()
                } else {
                    0.0
                };
                // A third wave the straight arm overhead, the others the forearm.
                let straight = st[4] < 0.3;
                let abd = if straight {
                    150.0
                } else {
                    (115.0 + 55.0 * st[0]) * a.clamp(0.9, 1.03)
                };
                let (sw, base, ew) = if straight { (15.0, 8.0, 4.0) } else { (8.0, 35.0, 28.0) };
                p.arms[side] = Arm {
                    clav: 10.0 * r,
                    flex: 6.0 + 15.0 * st[1] * r,
                    abd: 6.0 + (abd - 6.0) * r + sw * w * r,
                    elbow: 10.0,
                    elbow_side: r * (base + ew * w),
                };
                p.spine_side = 3.0 * r * if side == R { 1.0 } else { -1.0 };
                p.head_turn = 10.0 * r * st[2] * if side == R { -1.0 } else { 1.0 };
                p
            }
            Action::KickRight | Action::KickLeft => {
                let mut p = idle(t, self.sway);
                let mut e_total = 0.0f64;
                for &(t0, side) in &self.reps {
                    let d = |x: f64| t0 + x / sp;
                    let height = a.clamp(0.9, 1.1) * (60.0 + 35.0 * st[0]);
                    let flex = keys(
                        t,
                        &[
                            (d(0.0), 2.0),
                            (d(0.3), height * 0.85),
                            (d(0.45), height),
                            (d(0.55), height),
                            (d(0.75), height * 0.8),
                            (d(1.1), 2.0),
                        ],
                    );
                    let knee = keys(
                        t,
                        &[
                            (d(0.0), 4.0),
                            (d(0.3), 100.0),
                            (d(0.45), 8.0),
                            (d(0.55), 8.0),
                            (d(0.75), 100.0),
                            (d(1.1), 4.0),
                        ],
                    );
                    let e = keys(t, &[(d(-0.1), 0.0), (d(0.2), 1.0), (d(0.9), 1.0), (d(1.15), 0.0)]);
                    if e > 0.0 || (t >= d(0.0) && t <= d(1.1)) {
                        p.legs[side] = Leg {
                            flex,
                            abd: 2.0,
                            twist: 6.0,
                            knee,
                            foot: 20.0 * e,
                        };
                        p.legs[1 - side].knee = 4.0 + 12.0 * e;
                        p.legs[1 - side].flex = 2.0 + 8.0 * e;
                    }
                    e_total = e_total.max(e);
                }
                for s in [L, R] {
                    p.arms[s].abd = 6.0 + 25.0 * e_total * (0.5 + st[1]);
                    p.arms[s].elbow = 10.0 + 60.0 * e_total * st[2];
                }
                p.spine_bend = -10.0 * e_total;
                p
            }
            Action::Bow => {
                let mut p = idle(t, self.sway);
                let t0 = self.reps[0].0;
                let total = self.length_action();
                let depth = (58.0 + 37.0 * st[0]) * a.clamp(0.9, 1.03);
                let down = total * 0.38;
                let up = total * 0.38;
                let e = ss((t - t0) / down) * (1.0 - ss((t - (t0 + total - up)) / up));
                p.pelvis_pitch = 0.6 * depth * e;
                p.spine_bend = 0.4 * depth * e;
                p.neck_bend = 8.0 * e;
                p.head_bend = 10.0 * e;
                let hang = 0.4 + 0.6 * st[1];
                for s in [L, R] {
                    p.legs[s].flex = 2.0 + p.pelvis_pitch * 0.95;
                    p.legs[s].foot = 0.0;
                    p.arms[s].flex = 3.0 + depth * e * hang;
                }
                p
            }
            Action::Punch => {
                let mut p = idle(t, self.sway);
                let t0 = self.start;
                let end = self.start + self.length_action();
                let g = ss((t - t0 + 0.3) / 0.3) * (1.0 - ss((t - end) / 0.3));
                for s in [L, R] {
                    let (gf, ge) = if st[5] < 0.4 { (18.0, 80.0) } else { (32.0, 105.0) };
                    p.arms[s] = Arm {
                        clav: 3.0 * g,
                        flex: 3.0 + gf * g,
                        abd: 6.0 + 12.0 * g,
                        elbow: 10.0 + ge * g,
                        elbow_side: 0.0,
                    };
                    p.legs[s].knee = 4.0 + 12.0 * g;
                }
                p.legs[L].flex = 2.0 + 14.0 * g;
                p.legs[R].flex = 2.0 - 10.0 * g;
                let mut twist = 0.0;
                for &(tp, side) in &self.reps {
                    let d = |x: f64| tp + x / sp;
                    let x = keys(t, &[(d(0.0), 0.0), (d(0.14), 1.0), (d(0.2), 1.0), (d(0.42), 0.0)]) * a.min(1.0);
                    if x > 0.0 {
                        let arm = &mut p.arms[side];
                        arm.flex += (85.0 - arm.flex) * x;
                        arm.abd += (4.0 - arm.abd) * x;
                        arm.elbow += (6.0 - arm.elbow) * x;
                        twist += 26.0 * x * if side == R { 1.0 } else { -1.0 };
                    }
                }
                p.spine_twist = twist;
                p
            }
            Action::Sit => {
                let mut p = idle(t, self.sway);
                let t0 = self.start;
                let total = self.length_action();
                let down = 1.2 / sp;
                let rises = self.style[3] < 0.5;
                let s = if rises {
                    let up = 1.1 / sp;
                    ss((t - t0) / down) * (1.0 - ss((t - (t0 + total - up)) / up))
                } else {
                    ss((t - t0) / down)
                };
                let lean = (PI * s).sin();
                p.pelvis_pitch = 30.0 * lean * (0.7 + 0.6 * st[0]) + 4.0 * s;
                p.spine_bend = 10.0 * lean;
                for side in [L, R] {
                    p.legs[side] = Leg {
                        flex: p.pelvis_pitch + 86.0 * s * a.min(1.05),
                        abd: 4.0 + 6.0 * s,
                        twist: 6.0,
                        knee: 4.0 + 88.0 * s,
                        foot: 0.0,
                    };
                    p.arms[side] = Arm {
                        clav: 0.0,
                        flex: 3.0 + 45.0 * s,
                        abd: 6.0,
                        elbow: 10.0 + 35.0 * s * st[1],
                        elbow_side: 0.0,
                    };
                }
                p
            }
        }
    }

    /// Duration of the discrete action part (without lead-in and lead-out).
    fn length_action(&self) -> f64 {
        self.action_len
    }
}

// ---------------------------------------------------------------------------
// Generation

fn clip_seed(seed: u64, action: Action, index: usize) -> u64 {
    let a = Action::ALL.iter().position(|&x| x == action).unwrap_or(0) as u64;
    let mut r = Rng::new(seed ^ 0x005E_ED0F_5A17);
    let s1 = r.next_u64();
    let mut r = Rng::new(s1 ^ (a + 1).wrapping_mul(0xA24B_AED4_963E_E407));
    let s2 = r.next_u64();
    Rng::new(s2 ^ (index as u64 + 1).wrapping_mul(0x9FB2_1C65_1E98_DF25)).next_u64()
}

/// Slow random drift of one channel: two sinusoids.
#[derive(Debug, Clone, Copy)]
struct Drift {
    amp: [f64; 2],
    freq: [f64; 2],
    phase: [f64; 2],
}

impl Drift {
    fn draw(rng: &mut Rng, scale: f64) -> Drift {
        Drift {
            amp: [scale * rng.range(0.3, 1.0), scale * rng.range(0.2, 0.7)],
            freq: [rng.range(0.15, 0.5), rng.range(0.5, 1.2)],
            phase: [rng.range(0.0, 2.0 * PI), rng.range(0.0, 2.0 * PI)],
        }
    }
    fn at(&self, t: f64) -> f64 {
        self.amp[0] * (2.0 * PI * self.freq[0] * t + self.phase[0]).sin()
            + self.amp[1] * (2.0 * PI * self.freq[1] * t + self.phase[1]).sin()
    }
}

fn angles_of(p: &Pose, yaw: f64) -> Angles {
    let mut a = [[0.0; 3]; JOINTS];
    a[HIPS] = [yaw + p.pelvis_yaw, p.pelvis_pitch, p.pelvis_roll];
    a[SPINE] = [0.5 * p.spine_side, 0.5 * p.spine_bend, 0.5 * p.spine_twist];
    a[SPINE1] = [0.5 * p.spine_side, 0.5 * p.spine_bend, 0.5 * p.spine_twist];
    a[NECK] = [0.0, p.neck_bend, 0.0];
    a[HEAD] = [0.0, p.head_bend, p.head_turn];
    for (s, c, u) in [(L, L_CLAV, L_UPLEG), (R, R_CLAV, R_UPLEG)] {
        let sg = if s == L { 1.0 } else { -1.0 };
        let arm = &p.arms[s];
        a[c] = [sg * arm.clav, 0.0, 0.0];
        a[c + 1] = [sg * arm.abd, -arm.flex, 0.0];
        a[c + 2] = [sg * arm.elbow_side, -arm.elbow, 0.0];
        let leg = &p.legs[s];
        a[u] = [sg * leg.abd, -leg.flex, sg * leg.twist];
        a[u + 1] = [0.0, leg.knee, 0.0];
        a[u + 2] = [0.0, leg.foot - (p.pelvis_pitch - leg.flex + leg.knee), 0.0];
    }
    a
}

/// Synthesizes clip `index` of `action` for `seed`.
pub fn generate(seed: u64, action: Action, index: usize) -> SynthClip {
    let mut rng = Rng::new(clip_seed(seed, action, index));
    let height = rng.range(150.0, 195.0);
    let body = Body::draw(&mut rng, height);
    let plan = Plan::draw(&mut rng, action);
    let turning = matches!(action, Action::Walk | Action::Run);
    let (bvh, fs, noise, facing, frames) = render(&mut rng, &body, height, &|t| plan.pose_at(t), plan.length, turning);
    SynthClip {
        file_name: format!("{}_{:03}.bvh", action.label(), index),
        action,
        params: ClipParams {
            height_cm: height,
            speed: plan.speed,
            amplitude: plan.amp,
            facing_deg: facing,
            start: plan.start,
            noise_deg: noise,
            frame_rate: fs,
            frames,
        },
        bvh,
    }
}

// ---------------------------------------------------------------------------
// Composed clips: an upper-body action over a lower-body one

/// What the legs do in a composed clip.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Lower {
    /// Standing (the idle stance of the upper action's own clip).
    Stand,
    /// Walking, with the walk's curve.
    Walk,
    /// Squatting repeatedly.
    Squat,
}

impl Lower {
    /// All lower-body parts.
    pub const ALL: [Lower; 3] = [Lower::Stand, Lower::Walk, Lower::Squat];

    /// The lower-body label.
    pub const fn label(self) -> &'static str {
        match self {
            Lower::Stand => "stand",
            Lower::Walk => "walk",
            Lower::Squat => "squat",
        }
    }
}

/// The upper-body actions composed clips perform.
pub const UPPER_ACTIONS: [Action; 3] = [Action::WaveRight, Action::WaveLeft, Action::Punch];

/// One composed clip: `upper` performed by the arms (and the spine's twist)
/// while the legs, pelvis and root do `lower`.
#[derive(Debug, Clone, PartialEq)]
pub struct ComposedClip {
    /// File name, `<upper>__<lower>_<NNN>.bvh`.
    pub file_name: String,
    pub upper: Action,
    pub lower: Lower,
    /// The drawn parameters (speed and amplitude of the upper action).
    pub params: ClipParams,
    /// The BVH text.
    pub bvh: String,
}

impl ComposedClip {
    /// The label per part, `upper=wave_right;lower=walk` (what `pgmotion eval
    /// --label-part upper|lower` reads).
    pub fn label(&self) -> String {
        format!("upper={};lower={}", self.upper.label(), self.lower.label())
    }
}

fn composed_seed(seed: u64, upper: Action, lower: Lower, index: usize) -> u64 {
    let u = Action::ALL.iter().position(|&x| x == upper).unwrap_or(0) as u64;
    let l = Lower::ALL.iter().position(|&x| x == lower).unwrap_or(0) as u64;
    let mut r = Rng::new(seed ^ 0xC0_4D05_ED17);
    let s1 = r.next_u64() ^ (u * 16 + l + 1).wrapping_mul(0xA24B_AED4_963E_E407);
    Rng::new(Rng::new(s1).next_u64() ^ (index as u64 + 1).wrapping_mul(0x9FB2_1C65_1E98_DF25)).next_u64()
}

/// Synthesizes composed clip `index` of (`upper`, `lower`) for `seed`: the
/// clip lasts as long as the upper action's own clip would; the arms and the
/// spine's twist follow the upper action, everything else the lower one.
pub fn generate_composed(seed: u64, upper: Action, lower: Lower, index: usize) -> ComposedClip {
    let mut rng = Rng::new(composed_seed(seed, upper, lower, index));
    let height = rng.range(150.0, 195.0);
    let body = Body::draw(&mut rng, height);
    let up = Plan::draw(&mut rng, upper);
    let low = match lower {
        Lower::Stand => None,
        Lower::Walk => Some(Plan::draw(&mut rng, Action::Walk)),
        Lower::Squat => Some(Plan::draw(&mut rng, Action::Squat)),
    };
    let pose_at = |t: f64| {
        let u = up.pose_at(t);
        match &low {
            None => u,
            Some(l) => {
                let mut p = l.pose_at(t);
                p.arms = u.arms;
                p.spine_twist = u.spine_twist;
                p
            }
        }
    };
    let (bvh, fs, noise, facing, frames) = render(&mut rng, &body, height, &pose_at, up.length, lower == Lower::Walk);
    ComposedClip {
        file_name: format!("{}__{}_{:03}.bvh", upper.label(), lower.label(), index),
        upper,
        lower,
        params: ClipParams {
            height_cm: height,
            speed: up.speed,
            amplitude: up.amp,
            facing_deg: facing,
            start: up.start,
            noise_deg: noise,
            frame_rate: fs,
            frames,
        },
        bvh,
    }
}

/// Every composed clip: for each upper action and each lower part, `per_pair` clips.
pub fn composed_corpus(seed: u64, per_pair: usize) -> Vec<ComposedClip> {
    let mut out = Vec::new();
    for &u in &UPPER_ACTIONS {
        for &l in &Lower::ALL {
            for i in 0..per_pair {
                out.push(generate_composed(seed, u, l, i));
            }
        }
    }
    out
}

/// Writes the composed corpus to `dir`: one BVH per clip and `labels.csv`
/// (`file,label` with labels per part, `upper=punch;lower=squat`).
pub fn write_composed_corpus(dir: &Path, seed: u64, per_pair: usize) -> std::io::Result<Vec<ComposedClip>> {
    std::fs::create_dir_all(dir)?;
    let clips = composed_corpus(seed, per_pair);
    let mut labels = String::from("file,label\n");
    for c in &clips {
        std::fs::write(dir.join(&c.file_name), c.bvh.as_bytes())?;
        let _ = writeln!(labels, "{},{}", c.file_name, c.label());
    }
    std::fs::write(dir.join("labels.csv"), labels)?;
    Ok(clips)
}

/// Draws the clip's frame rate, noise, facing and drift from `rng`, then
/// animates `pose_at` over `length` seconds: the BVH text, frame rate, noise
/// scale, facing and frame count.
fn render(
    rng: &mut Rng,
    body: &Body,
    height: f64,
    pose_at: &dyn Fn(f64) -> Pose,
    length: f64,
    turning: bool,
) -> (String, f64, f64, f64, usize) {
    let fs = if rng.chance(0.5) { 30.0 } else { 60.0 };
    let noise = rng.range(0.5, 3.5);
    let facing = rng.range(0.0, 360.0);
    let turn = if turning { rng.range(-15.0, 15.0) } else { 0.0 };
    let mut drift = [[Drift {
        amp: [0.0; 2],
        freq: [0.0; 2],
        phase: [0.0; 2],
    }; 3]; JOINTS];
    for (j, d) in drift.iter_mut().enumerate() {
        // Legs carry the body: less drift there, or the free foot wanders.
        let scale = if j >= L_UPLEG {
            0.25
        } else if j <= SPINE1 {
            0.5
        } else {
            1.0
        };
        for c in d.iter_mut() {
            *c = Drift::draw(rng, noise * scale);
        }
    }
    let frames = ((length * fs).round() as usize).max(30);
    let dt = 1.0 / fs;
    let mut root = [0.0f64; 3];
    let mut prev_rel: Option<[V3; 2]> = None;
    let mut vel = [0.0f64; 2];
    let mut motion = String::with_capacity(frames * JOINTS * 3 * 9);
    for f in 0..frames {
        let t = f as f64 * dt;
        let pose = pose_at(t);
        let yaw = facing + turn * t;
        let mut ang = angles_of(&pose, yaw);
        for j in 0..JOINTS {
            for k in 0..3 {
                if j == HIPS && k == 0 {
                    continue;
                }
                let jitter = if j >= L_UPLEG || j == HIPS { 0.02 } else { 0.08 };
                ang[j][k] += drift[j][k].at(t) + jitter * noise * (2.0 * rng.unit() - 1.0);
            }
        }
        let (pos, ends) = fk(body, &ang);
        // Foot points per side: ankle, ball, toe tip.
        let foot_pts = |s: usize| {
            let u = if s == L { L_UPLEG } else { R_UPLEG };
            [pos[u + 2], pos[u + 3], ends[3 + s]]
        };
        let low = |s: usize| foot_pts(s).iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
        let (ll, lr) = (low(L), low(R));
        let support = if ll <= lr { L } else { R };
        let balls = [foot_pts(L)[1], foot_pts(R)[1]];
        root[1] = -ll.min(lr) + pose.lift * height;
        if f > 0 {
            let airborne = pose.lift > 1e-9;
            if airborne {
                if let Some(v) = pose.fly {
                    let (s, c) = yaw.to_radians().sin_cos();
                    vel = [v * height * s, v * height * c];
                }
                root[0] += vel[0] * dt;
                root[2] += vel[1] * dt;
            } else if let Some(prev) = prev_rel {
                let dx = balls[support][0] - prev[support][0];
                let dz = balls[support][2] - prev[support][2];
                root[0] -= dx;
                root[2] -= dz;
                vel = [0.7 * vel[0] - 0.3 * dx / dt, 0.7 * vel[1] - 0.3 * dz / dt];
            }
        }
        prev_rel = Some(balls);
        let _ = write!(motion, "{:.4} {:.4} {:.4}", root[0], root[1], root[2]);
        for a in &ang {
            let _ = write!(motion, " {:.4} {:.4} {:.4}", a[0], a[1], a[2]);
        }
        motion.push('\n');
    }
    let mut bvh = String::with_capacity(motion.len() + 4096);
    bvh.push_str("HIERARCHY\n");
    write_joint(&mut bvh, body, HIPS, 0);
    bvh.push_str("MOTION\n");
    let _ = writeln!(bvh, "Frames: {frames}");
    let _ = writeln!(bvh, "Frame Time: {:.7}", 1.0 / fs);
    bvh.push_str(&motion);
    (bvh, fs, noise, facing, frames)
}

fn write_joint(out: &mut String, body: &Body, j: usize, depth: usize) {
    let ind = "\t".repeat(depth);
    let o = body.offset[j];
    if j == HIPS {
        let _ = writeln!(out, "ROOT {}", NAMES[j]);
    } else {
        let _ = writeln!(out, "{ind}JOINT {}", NAMES[j]);
    }
    let _ = writeln!(out, "{ind}{{");
    let _ = writeln!(out, "{ind}\tOFFSET {:.4} {:.4} {:.4}", o[0], o[1], o[2]);
    if j == HIPS {
        let _ = writeln!(
            out,
            "{ind}\tCHANNELS 6 Xposition Yposition Zposition Yrotation Xrotation Zrotation"
        );
    } else {
        let _ = writeln!(out, "{ind}\tCHANNELS 3 Zrotation Xrotation Yrotation");
    }
    for (c, &parent) in PARENT.iter().enumerate() {
        if parent == j {
            write_joint(out, body, c, depth + 1);
        }
    }
    for (p, off) in &body.ends {
        if *p == j {
            let _ = writeln!(out, "{ind}\tEnd Site");
            let _ = writeln!(out, "{ind}\t{{");
            let _ = writeln!(out, "{ind}\t\tOFFSET {:.4} {:.4} {:.4}", off[0], off[1], off[2]);
            let _ = writeln!(out, "{ind}\t}}");
        }
    }
    let _ = writeln!(out, "{ind}}}");
}
