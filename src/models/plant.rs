//! What the project's plants have in common, so that both plant FMUs hold and step them
//! the same way (`fmu_models::PlantSlot`).

use crate::integrator::StepFailure;

/// A continuous plant: built at an initial state, stepped with inputs held constant.
pub trait Plant {
    type Params: Copy;
    type State: Copy;
    type Inputs;

    fn new(params: Self::Params, state: Self::State) -> Self;
    fn state(&self) -> Self::State;
    /// The parameters of the next step (tunable ones may change between steps).
    fn set_params(&mut self, params: Self::Params);
    /// A state set from outside (model exchange's solver owns the state).
    fn set_state(&mut self, state: Self::State);
    /// Advance by `h` seconds with the inputs held; on failure the state is unchanged.
    fn step(&mut self, inputs: &Self::Inputs, h: f64) -> Result<(), StepFailure>;
}
