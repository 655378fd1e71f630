//! Helpers shared by the cross-crate tests: a tiny learner and ways to run the loop.

use il_core::{
    Action, Check, IterationRecord, LabelledSet, Learner, LearnerError, LoopConfig, Observation, Policy, QeDagger,
    SeededRng, Selector, UpdateStats,
};
use il_envs::{PointMass, PointMassExpert};

/// A 1-nearest-neighbour learner on PointMass's goal offset `(goal - position)`: the smallest
/// learner that needs a few dozen well-placed labels to act like the expert. Before any data it
/// always takes action 0.
#[derive(Clone, Debug, Default)]
pub struct OffsetNearestNeighbour {
    points: Vec<([f32; 2], Action)>,
}

fn offset(obs: &Observation) -> Result<[f32; 2], LearnerError> {
    match obs.as_slice() {
        Some(&[x, y, gx, gy]) => Ok([gx - x, gy - y]),
        _ => Err(LearnerError::InvalidInput(format!(
            "expected a PointMass observation of 4 values, got shape {:?}",
            obs.shape()
        ))),
    }
}

impl Policy for OffsetNearestNeighbour {
    fn act(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        let q = offset(obs)?;
        let dist = |p: &[f32; 2]| (p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2);
        Ok(self
            .points
            .iter()
            .min_by(|a, b| dist(&a.0).total_cmp(&dist(&b.0)))
            .map_or(Action::Discrete(0), |(_, a)| a.clone()))
    }
}

impl Learner for OffsetNearestNeighbour {
    fn update(&mut self, data: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        self.points = data
            .iter()
            .map(|(o, a)| Ok((offset(o)?, a.clone())))
            .collect::<Result<_, LearnerError>>()?;
        Ok(UpdateStats::default())
    }
}

/// The PointMass run of `selector` with `config` and `seed`, its records, and its loop.
pub fn point_mass_run<S: Selector>(
    config: LoopConfig,
    seed: u64,
    selector: S,
) -> (
    Vec<IterationRecord>,
    QeDagger<PointMass, PointMassExpert, OffsetNearestNeighbour, S>,
) {
    let mut run = QeDagger::new(
        config.check().expect("test configs are valid"),
        seed,
        PointMass::discrete(),
        PointMassExpert::Discrete,
        OffsetNearestNeighbour::default(),
        selector,
    );
    let mut records = Vec::new();
    run.run(|r| records.push(r.clone()))
        .expect("the PointMass run succeeds");
    (records, run)
}

/// Records without their wall time, which is the one field that is not a function of the seed.
pub fn without_wall_time(records: &[IterationRecord]) -> Vec<IterationRecord> {
    records
        .iter()
        .map(|r| IterationRecord {
            wall_seconds: 0.0,
            ..r.clone()
        })
        .collect()
}
