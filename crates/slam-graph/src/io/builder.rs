//! What the three readers share after tokenizing: the record layouts (a pose vertex, a
//! pose-pose edge, a pose-landmark edge), building factors with line-numbered errors, and
//! finishing the file (initial values for vertices without a line, every variable
//! accounted for, warnings for unknown tags).

use std::collections::BTreeMap;

use nalgebra::{DMatrix, Matrix2, Matrix3};
use slam_core::{Point2, Point3, Pose2, Pose3};

use super::GraphFile;
use super::lines::Line;
use crate::error::{GraphError, ParseErrorKind, Result};
use crate::factor::Factor;
use crate::graph::Graph;
use crate::init::fill_missing_values;
use crate::key::{Key, Point3Key, PointKey, Pose3Key, PoseKey};
use crate::noise::{Information, InformationRepair};
use crate::values::Values;

/// A pose from file numbers, kept bit-exact when the angle is already in (-pi, pi]
/// (so writing and reading again reproduces it), wrapped otherwise.
pub(crate) fn exact_pose([x, y, theta]: [f64; 3]) -> Pose2 {
    if theta > -std::f64::consts::PI && theta <= std::f64::consts::PI {
        Pose2 { x, y, theta }
    } else {
        Pose2::new(x, y, theta)
    }
}

/// `TAG id x y theta`.
fn pose_vertex(line: &Line<'_>) -> Result<(u64, Pose2)> {
    line.expect_len(4)?;
    Ok((line.id(1)?, exact_pose(line.numbers(2)?)))
}

/// `TAG id x y`.
fn point_vertex(line: &Line<'_>) -> Result<(u64, Point2)> {
    line.expect_len(3)?;
    let [x, y] = line.numbers(2)?;
    Ok((line.id(1)?, Point2::new(x, y)))
}

/// `TAG i j dx dy dtheta e1 .. e6`: the two pose ids, the measured relative pose and
/// the six matrix entries in file order.
fn pose_edge(line: &Line<'_>) -> Result<(PoseKey, PoseKey, Pose2, [f64; 6])> {
    line.expect_len(11)?;
    Ok((
        PoseKey(line.id(1)?),
        PoseKey(line.id(2)?),
        exact_pose(line.numbers(3)?),
        line.numbers(6)?,
    ))
}

/// `TAG i j x y e1 e2 e3`: pose id, landmark id, robot-frame position and the three
/// matrix entries in file order.
fn point_edge(line: &Line<'_>) -> Result<(PoseKey, PointKey, Point2, [f64; 3])> {
    line.expect_len(7)?;
    let [x, y] = line.numbers(3)?;
    Ok((
        PoseKey(line.id(1)?),
        PointKey(line.id(2)?),
        Point2::new(x, y),
        line.numbers(5)?,
    ))
}

/// The upper triangle, row-major, `[a11 a12 a13 a22 a23 a33]` as a matrix.
pub(crate) fn upper3([a11, a12, a13, a22, a23, a33]: [f64; 6]) -> Matrix3<f64> {
    Matrix3::new(a11, a12, a13, 0.0, a22, a23, 0.0, 0.0, a33)
}

/// The upper triangle, row-major, `[a11 a12 a22]` as a matrix.
pub(crate) fn upper2([a11, a12, a22]: [f64; 3]) -> Matrix2<f64> {
    Matrix2::new(a11, a12, 0.0, a22)
}

/// An information matrix built by `make`, with its errors (and a non-finite square root
/// from entries near the float range) reported at `line`.
fn information(line: &Line<'_>, make: impl FnOnce(&str) -> Result<(Information, bool)>) -> Result<(Information, bool)> {
    let what = line.fields.iter().take(3).copied().collect::<Vec<_>>().join(" ");
    let (info, repaired) = make(&what).map_err(|e| match e {
        GraphError::NotPositiveDefinite { detail, .. } => line.error(ParseErrorKind::NotPositiveDefinite { detail }),
        other => line.error(ParseErrorKind::Factor(other.to_string())),
    })?;
    if info.matrix().iter().chain(info.sqrt().iter()).all(|v| v.is_finite()) {
        Ok((info, repaired))
    } else {
        Err(line.error(ParseErrorKind::NotPositiveDefinite {
            detail: "entries overflow the float range".into(),
        }))
    }
}

/// The graph being read: values from vertex lines, factors from edge lines, the first
/// line naming each variable (for errors about it) and the unknown tags.
pub(crate) struct GraphBuilder<'a> {
    file: &'a str,
    pub(crate) graph: Graph,
    pub(crate) values: Values,
    /// Ids that have a vertex line (g2o poses and landmarks share this space).
    vertex_ids: BTreeMap<u64, usize>,
    first_use: BTreeMap<Key, usize>,
    unknown: BTreeMap<String, (usize, usize)>,
    records: usize,
    /// Information matrices replaced by their nearest SPD matrix.
    repaired: usize,
    /// The dimension (2 or 3) of the first record, its line and tag.
    dim: Option<(u8, usize, String)>,
    /// The line of each factor, in graph order.
    factor_lines: Vec<usize>,
}

/// A pose from the seven numbers `x y z qx qy qz qw` starting at field `first`; a zero
/// quaternion is an error at the line. A quaternion already of unit norm (to 4 ulp) is
/// kept bit-exact, so writing a pose and reading it again reproduces it; any other is
/// normalized.
pub(crate) fn pose3_of(line: &Line<'_>, first: usize) -> Result<Pose3> {
    let [x, y, z, qx, qy, qz, qw] = line.numbers(first)?;
    let q = nalgebra::Quaternion::new(qw, qx, qy, qz);
    if (q.norm_squared() - 1.0).abs() <= 4.0 * f64::EPSILON {
        return Ok(Pose3::new(
            nalgebra::Vector3::new(x, y, z),
            nalgebra::UnitQuaternion::new_unchecked(q),
        ));
    }
    Pose3::from_translation_quaternion(x, y, z, qx, qy, qz, qw).ok_or_else(|| {
        line.error(ParseErrorKind::Factor(
            "the quaternion has zero or non-finite norm".into(),
        ))
    })
}

/// The `n x n` matrix whose upper triangle, row-major, is `upper`.
pub(crate) fn upper_matrix(n: usize, upper: &[f64]) -> DMatrix<f64> {
    let mut it = upper.iter();
    let mut m = DMatrix::zeros(n, n);
    for (r, c) in (0..n).flat_map(|r| (r..n).map(move |c| (r, c))) {
        if let (Some(v), Some(entry)) = (it.next(), m.get_mut((r, c))) {
            *entry = *v;
        }
    }
    m
}

impl<'a> GraphBuilder<'a> {
    /// Nothing read yet from `file`.
    pub(crate) fn new(file: &'a str) -> Self {
        Self {
            file,
            graph: Graph::new(),
            values: Values::new(),
            vertex_ids: BTreeMap::new(),
            first_use: BTreeMap::new(),
            unknown: BTreeMap::new(),
            records: 0,
            repaired: 0,
            dim: None,
            factor_lines: Vec::new(),
        }
    }

    fn claim_vertex(&mut self, line: &Line<'_>, id: u64) -> Result<()> {
        self.records += 1;
        if self.vertex_ids.insert(id, line.number).is_some() {
            return Err(line.error(ParseErrorKind::DuplicateVertex { id }));
        }
        Ok(())
    }

    /// The information, counted when it was repaired.
    fn counted(&mut self, (info, repaired): (Information, bool)) -> Information {
        self.repaired += usize::from(repaired);
        info
    }

    /// Record that `line` is a `d`-dimensional record; a file mixing 2-D and 3-D records
    /// is an error naming both lines.
    pub(crate) fn dimension(&mut self, line: &Line<'_>, d: u8) -> Result<()> {
        match &self.dim {
            None => {
                self.dim = Some((d, line.number, line.tag().to_string()));
                Ok(())
            }
            Some((first, _, _)) if *first == d => Ok(()),
            Some((first, at, tag)) => Err(line.error(ParseErrorKind::MixedDimensions {
                tag: line.tag().to_string(),
                dim: d,
                first_tag: tag.clone(),
                first_dim: *first,
                first_line: *at,
            })),
        }
    }

    /// A 3-D pose vertex line, `TAG id x y z qx qy qz qw`.
    pub(crate) fn pose3(&mut self, line: &Line<'_>) -> Result<()> {
        self.dimension(line, 3)?;
        line.expect_len(8)?;
        let id = line.id(1)?;
        let pose = pose3_of(line, 2)?;
        self.claim_vertex(line, id)?;
        self.values.insert(Pose3Key(id), pose);
        Ok(())
    }

    /// A 3-D point vertex line, `TAG id x y z`.
    pub(crate) fn point3(&mut self, line: &Line<'_>) -> Result<()> {
        self.dimension(line, 3)?;
        line.expect_len(4)?;
        let id = line.id(1)?;
        let [x, y, z] = line.numbers(2)?;
        self.claim_vertex(line, id)?;
        self.values.insert(Point3Key(id), Point3::new(x, y, z));
        Ok(())
    }

    /// An SE(3) edge line, `TAG i j x y z qx qy qz qw` and the 21-entry upper triangle of
    /// its 6x6 information (translation, rotation), repaired per `repair`.
    pub(crate) fn between3(&mut self, line: &Line<'_>, repair: InformationRepair) -> Result<()> {
        self.dimension(line, 3)?;
        line.expect_len(30)?;
        let (from, to) = (Pose3Key(line.id(1)?), Pose3Key(line.id(2)?));
        let measured = pose3_of(line, 3)?;
        let upper: [f64; 21] = line.numbers(10)?;
        let info = self.counted(information(line, |what| {
            Information::from_upper_repaired(&upper_matrix(6, &upper), what, repair)
        })?);
        self.factor(line, Factor::between3(from, to, measured, info))
    }

    /// A 3-D pose-point edge line, `TAG i j param x y z` and the 6-entry upper triangle of
    /// its information, seen by a sensor at `sensor` on the pose.
    pub(crate) fn pose3_point(&mut self, line: &Line<'_>, sensor: Pose3, repair: InformationRepair) -> Result<()> {
        self.dimension(line, 3)?;
        line.expect_len(12)?;
        let (pose, point) = (Pose3Key(line.id(1)?), Point3Key(line.id(2)?));
        let [x, y, z] = line.numbers(4)?;
        let upper: [f64; 6] = line.numbers(7)?;
        let info = self.counted(information(line, |what| {
            Information::from_upper_repaired(&upper_matrix(3, &upper), what, repair)
        })?);
        self.factor(
            line,
            Factor::pose3_point(pose, point, Point3::new(x, y, z), sensor, info),
        )
    }

    /// A pose vertex line, `TAG id x y theta`.
    pub(crate) fn pose(&mut self, line: &Line<'_>) -> Result<()> {
        self.dimension(line, 2)?;
        let (id, pose) = pose_vertex(line)?;
        self.claim_vertex(line, id)?;
        self.values.insert(PoseKey(id), pose);
        Ok(())
    }

    /// A landmark vertex line, `TAG id x y`.
    pub(crate) fn point(&mut self, line: &Line<'_>) -> Result<()> {
        self.dimension(line, 2)?;
        let (id, point) = point_vertex(line)?;
        self.claim_vertex(line, id)?;
        self.values.insert(PointKey(id), point);
        Ok(())
    }

    /// A pose-pose edge line, `TAG i j dx dy dtheta e1 .. e6`, as a between factor; `make`
    /// builds its information from the six matrix entries in file order (and the
    /// description of the factor for its errors), see [`information`].
    pub(crate) fn between(
        &mut self,
        line: &Line<'_>,
        make: impl FnOnce([f64; 6], &str) -> Result<(Information, bool)>,
    ) -> Result<()> {
        self.dimension(line, 2)?;
        let (from, to, measured, entries) = pose_edge(line)?;
        let info = self.counted(information(line, |what| make(entries, what))?);
        self.factor(line, Factor::between(from, to, measured, info))
    }

    /// A pose-landmark edge line, `TAG i j x y e1 e2 e3`, as a robot-frame landmark
    /// factor; `make` builds its information from the three matrix entries in file order
    /// (and the description of the factor for its errors), see [`information`].
    pub(crate) fn pose_point(
        &mut self,
        line: &Line<'_>,
        make: impl FnOnce([f64; 3], &str) -> Result<(Information, bool)>,
    ) -> Result<()> {
        self.dimension(line, 2)?;
        let (pose, point, measured, entries) = point_edge(line)?;
        let info = self.counted(information(line, |what| make(entries, what))?);
        self.factor(line, Factor::pose_point(pose, point, measured, info))
    }

    /// An edge line's factor (its construction error reported at the line).
    fn factor(&mut self, line: &Line<'_>, factor: Result<Factor>) -> Result<()> {
        self.records += 1;
        let factor = factor.map_err(|e| line.error(ParseErrorKind::Factor(e.to_string())))?;
        for key in factor.keys() {
            self.first_use.entry(*key).or_insert(line.number);
        }
        self.graph.add_factor(factor);
        self.factor_lines.push(line.number);
        Ok(())
    }

    /// A line whose tag the format does not define: counted, reported as one warning per
    /// tag. Never fails; the `Result` lets a reader's match arm end with it.
    pub(crate) fn unknown(&mut self, line: &Line<'_>) -> Result<()> {
        let entry = self.unknown.entry(line.tag().to_string()).or_insert((0, line.number));
        entry.0 += 1;
        Ok(())
    }

    /// The line that defines or first uses `key`, if any.
    pub(crate) fn line_of(&self, key: Key) -> Option<usize> {
        let id = key.id();
        self.first_use.get(&key).or_else(|| self.vertex_ids.get(&id)).copied()
    }

    fn error_at(&self, line: usize, kind: ParseErrorKind) -> GraphError {
        GraphError::Parse {
            file: self.file.to_string(),
            line,
            kind,
        }
    }

    /// The file read to its end after `lines` lines: an empty file is an error; variables
    /// without a vertex line are composed from the edges ([`fill_missing_values`]); a
    /// variable that still has no value, or whose composed value overflowed, is an error
    /// at the first line that names it.
    /// `filled_note` completes the warning `FILE: N variable(s) ...` about composed values
    /// (`None` for formats that never have vertex lines).
    pub(crate) fn finish(mut self, lines: usize, filled_note: Option<&str>) -> Result<GraphFile> {
        if self.records == 0 {
            if let Some((_, &(_, first))) = self.unknown.iter().min_by_key(|(_, (_, first))| *first) {
                let tags = self
                    .unknown
                    .iter()
                    .map(|(tag, (count, at))| format!("`{tag}` ({count} line(s), first at line {at})"))
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(self.error_at(first, ParseErrorKind::OnlyUnsupported { tags }));
            }
            return Err(self.error_at(lines + 1, ParseErrorKind::Empty));
        }
        // An edge that names a vertex id as another kind of variable than its vertex line
        // (a landmark edge to a pose) would get a second, composed variable of that id.
        for key in self.graph.keys() {
            if !self.values.contains(key)
                && let Some(&vertex_line) = self.vertex_ids.get(&key.id())
            {
                let line = self.first_use.get(&key).copied().unwrap_or(vertex_line);
                return Err(self.error_at(
                    line,
                    ParseErrorKind::WrongVertexKind {
                        used: key.to_string(),
                        id: key.id(),
                        vertex_line,
                    },
                ));
            }
        }
        let filled = fill_missing_values(&self.graph, &mut self.values)?;
        for key in self.graph.keys() {
            let (id, finite) = (key.id(), self.values.var(key).map(|v| v.is_finite()));
            let line = self.line_of(key).unwrap_or(lines + 1);
            match finite {
                None => return Err(self.error_at(line, ParseErrorKind::MissingVertex { id })),
                Some(false) => return Err(self.error_at(line, ParseErrorKind::ComposedNotFinite { id })),
                Some(true) => {}
            }
        }
        let file = self.file;
        let mut warnings: Vec<String> = self
            .unknown
            .into_iter()
            .map(|(tag, (count, first))| format!("{file}:{first}: unknown tag `{tag}` ignored ({count} line(s))"))
            .collect();
        if let Some(note) = filled_note.filter(|_| filled > 0) {
            warnings.push(format!("{file}: {filled} variable(s) {note}"));
        }
        if self.repaired > 0 {
            warnings.push(format!(
                "{file}: {} information matri(ces) not positive definite, replaced by the nearest SPD matrix",
                self.repaired
            ));
        }
        Ok(GraphFile {
            graph: self.graph,
            values: self.values,
            warnings,
            repaired: self.repaired,
            factor_lines: self.factor_lines,
        })
    }
}
