//! Writing a planned step into the EKF state (the part of a step that cannot fail): the
//! predicted pose, new landmarks, the batched or sequential update, and the candidate
//! bookkeeping that confirms or drops landmarks.

use nalgebra::{DMatrix, DVector, Matrix2};
use slam_assoc::{Association, TrackStatus};
use slam_core::{EstimatedPose, LandmarkKey, MeasurementModel, Pose2, Step, wrap_angle};

use super::{EkfSlam, EkfState, LandmarkSlot, StepPlan, UpdateReport, linearize_at};
use crate::config::{Linearization, UpdateMode};
use crate::predict::commit;
use crate::update::{SparseJacobian, apply, augment};

impl EkfSlam {
    /// Write a plan into the state. Cannot fail.
    pub(super) fn commit(&mut self, step: &Step, plan: StepPlan) {
        let noise = self.measurement.noise();
        let k = self.state.steps;
        let st = &mut self.state;
        commit(&mut st.mean, &mut st.cov, &plan.predicted);
        st.prior_pose = plan.predicted.pose;
        let mut outcomes = plan.outcomes;
        for (i, inv) in &plan.new_landmarks {
            augment(&mut st.mean, &mut st.cov, inv, &noise);
            let key = LandmarkKey::of_index(st.next_key);
            st.next_key += 1;
            st.landmarks.push(LandmarkSlot {
                key,
                id: step.observations[*i].id,
                first_estimate: inv.landmark,
            });
            if let Some(t) = st.tracker.as_mut() {
                t.start(key, k as u64);
            }
            outcomes[*i].association = Association::New;
        }
        let mut joint_nis = plan.joint_nis;
        match self.config.update {
            UpdateMode::Batched if !plan.rows.is_empty() => {
                apply(
                    &mut st.mean,
                    &mut st.cov,
                    &plan.rows,
                    &plan.chol_l,
                    &plan.nu,
                    &mut st.scratch,
                );
                st.mean[2] = wrap_angle(st.mean[2]);
            }
            UpdateMode::Batched => {}
            UpdateMode::Sequential => {
                joint_nis = 0.0;
                for (row, &i) in plan.rows.iter().zip(&plan.paired) {
                    let nis = sequential_update(
                        st,
                        self.measurement.as_ref(),
                        self.config.linearization,
                        row.slot,
                        &step.observations[i].z,
                        &noise,
                    );
                    outcomes[i].nis = nis;
                    joint_nis += nis.unwrap_or(0.0);
                }
            }
        }
        st.time = step.time;
        st.steps += 1;
        st.report = UpdateReport {
            outcomes,
            joint_nis,
            dof: plan.nu.len(),
        };
        self.track_candidates(k, &plan.seen, !step.observations.is_empty());
        let st = &mut self.state;
        st.path.push(EstimatedPose {
            time: step.time,
            pose: Pose2::new(st.mean[0], st.mean[1], st.mean[2]),
            covariance: Some(st.cov.block::<3, 3>(0, 0)),
        });
    }

    /// Candidate bookkeeping after an update: count sightings, and misses in view at a step
    /// whose sensor reported (`sensed`: the step has observations; a log does not tell an
    /// empty scan from no scan, and a camera at a lower rate than the odometry would
    /// otherwise miss every landmark at every step in between); remove dropped landmarks (the
    /// last landmark is swapped into the freed slot).
    fn track_candidates(&mut self, k: usize, seen: &[LandmarkKey], sensed: bool) {
        let Some(mut tracker) = self.state.tracker.take() else {
            return;
        };
        let pose = self.pose();
        let in_view: Vec<LandmarkKey> = match self.config.view.filter(|_| sensed) {
            Some(view) => (0..self.state.landmarks.len())
                .filter(|&s| view.contains(self.measurement.as_ref(), &pose, &self.landmark_point(s)))
                .map(|s| self.state.landmarks[s].key)
                .collect(),
            None => Vec::new(),
        };
        let events = tracker.update(k as u64, seen, &in_view);
        for key in events.dropped {
            if let Some(slot) = self.state.landmarks.iter().position(|l| l.key == key) {
                self.remove_slot(slot);
            }
        }
        self.state.tracker = Some(tracker);
    }

    pub(crate) fn remove_slot(&mut self, slot: usize) {
        let st = &mut self.state;
        let last = st.landmarks.len() - 1;
        st.cov.swap_remove_pair(3 + 2 * slot, 3 + 2 * last);
        st.mean.swap(3 + 2 * slot, 3 + 2 * last);
        st.mean.swap(4 + 2 * slot, 4 + 2 * last);
        st.mean.truncate(st.mean.len() - 2);
        st.landmarks.swap_remove(slot);
    }

    pub(super) fn is_confirmed(&self, key: LandmarkKey) -> bool {
        self.state
            .tracker
            .as_ref()
            .is_none_or(|t| t.status(key) == Some(TrackStatus::Confirmed))
    }
}

/// One observation's update relinearized at the current state (the iterated alternative to
/// the batched update: each observation sees the estimate its predecessors corrected).
/// Returns its NIS, or `None` when the landmark cannot be linearized now (it is skipped,
/// which keeps the commit infallible).
fn sequential_update(
    st: &mut EkfState,
    model: &dyn MeasurementModel,
    linearization: Linearization,
    slot: usize,
    z: &nalgebra::Vector2<f64>,
    noise: &Matrix2<f64>,
) -> Option<f64> {
    let pose = Pose2::new(st.mean[0], st.mean[1], st.mean[2]);
    let l = 3 + 2 * slot;
    let lin = linearize_at(model, linearization, &pose, st, slot)?;
    let (hx, hl) = (lin.jac_pose, lin.jac_landmark);
    let pxl = st.cov.block::<3, 2>(0, l);
    let s = hx * st.cov.block::<3, 3>(0, 0) * hx.transpose()
        + hx * pxl * hl.transpose()
        + hl * pxl.transpose() * hx.transpose()
        + hl * st.cov.block::<2, 2>(l, l) * hl.transpose()
        + noise;
    let s = slam_core::symmetrize(&s);
    let chol = nalgebra::Cholesky::new(s)?;
    let nu = model.innovation(z, &lin.z);
    let nis = nu.dot(&chol.solve(&nu));
    let chol_l = DMatrix::from_column_slice(2, 2, chol.l().as_slice());
    let nu = DVector::from_column_slice(nu.as_slice());
    let row = SparseJacobian {
        slot,
        jac_pose: hx,
        jac_landmark: hl,
    };
    apply(&mut st.mean, &mut st.cov, &[row], &chol_l, &nu, &mut st.scratch);
    st.mean[2] = wrap_angle(st.mean[2]);
    Some(nis)
}
