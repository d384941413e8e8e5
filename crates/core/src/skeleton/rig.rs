//! A rig: a format-independent skeleton (points, parents, rest offsets).

use serde::Serialize;

use crate::canonical::Vec3;

/// The format a rig came from (it decides which naming rules apply).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum RigKind {
    /// BVH: points are joint origins and End Sites.
    Bvh,
    /// ASF: points are the root and the bones' end points.
    Asf,
}

/// One point of a rig.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RigPoint {
    /// The name in the file (BVH End Sites: `"<parent>/End Site"`).
    pub name: String,
    /// Parent point (smaller index).
    pub parent: Option<usize>,
    /// Rest offset from the parent (BVH OFFSET; ASF direction·length).
    pub offset: Vec3,
    /// True for a BVH End Site.
    pub end_site: bool,
}

/// A skeleton: its points in topological order (parents first).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rig {
    /// Which format it came from.
    pub kind: RigKind,
    /// The points.
    pub points: Vec<RigPoint>,
}

/// The name used for matching: the part after the last `:`.
pub fn base_name(name: &str) -> &str {
    // A byte scan (':' is ASCII, so the cut is a character boundary); names
    // are short, and the mapping calls this for every point per lookup.
    match name.bytes().rposition(|c| c == b':') {
        Some(i) => name.get(i + 1..).unwrap_or(""),
        None => name,
    }
}

impl Rig {
    /// Index of the first point whose [`base_name`] equals `name`, ignoring
    /// ASCII case. End Sites only match their full `"<parent>/End Site"`.
    pub fn find(&self, name: &str) -> Option<usize> {
        let want = base_name(name);
        self.points
            .iter()
            .position(|p| base_name(&p.name).eq_ignore_ascii_case(want))
    }

    /// Index of the point named exactly `name` (as in the file), else by
    /// [`Rig::find`].
    pub fn find_exact_or_base(&self, name: &str) -> Option<usize> {
        self.points
            .iter()
            .position(|p| p.name == name)
            .or_else(|| self.find(name))
    }

    /// Names of the non-End-Site points.
    pub fn joint_names(&self) -> Vec<String> {
        self.points
            .iter()
            .filter(|p| !p.end_site)
            .map(|p| p.name.clone())
            .collect()
    }

    /// True when `anc` is a proper ancestor of `p`.
    pub fn is_ancestor(&self, anc: usize, p: usize) -> bool {
        let mut cur = self.points.get(p).and_then(|q| q.parent);
        let mut steps = 0;
        while let Some(c) = cur {
            if c == anc {
                return true;
            }
            steps += 1;
            if steps > self.points.len() {
                return false;
            }
            cur = self.points.get(c).and_then(|q| q.parent);
        }
        false
    }

    /// The End Sites directly under point `p`.
    pub fn end_sites_of(&self, p: usize) -> impl Iterator<Item = usize> + '_ {
        self.points
            .iter()
            .enumerate()
            .filter(move |(_, q)| q.end_site && q.parent == Some(p))
            .map(|(i, _)| i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn base_name_strips_namespaces() {
        assert_eq!(base_name("mixamorig:Hips"), "Hips");
        assert_eq!(base_name("a:b:LeftArm"), "LeftArm");
        assert_eq!(base_name("Hips"), "Hips");
    }
}
