//! Every exported function against the bindgen typedefs of the official FMI 2.0.4
//! headers (through fmi-sys): this fails to compile when a signature drifts.

use fmi::fmi2::binding as sys;

diffdrive::export_fmu!(diffdrive::fmu_models::wheel_drive::WheelDrive);
use __fmi2_exports::*;

const _: sys::fmi2GetTypesPlatformTYPE = Some(fmi2GetTypesPlatform);
const _: sys::fmi2GetVersionTYPE = Some(fmi2GetVersion);
const _: sys::fmi2SetDebugLoggingTYPE = Some(fmi2SetDebugLogging);
// The callback struct is a distinct (nominal) type on each side: the signature is checked
// with the header's scalar types and the struct's layout in the test below.
const _: unsafe extern "C" fn(
    sys::fmi2String,
    sys::fmi2Type,
    sys::fmi2String,
    sys::fmi2String,
    *const diffdrive::fmi2::types::fmi2CallbackFunctions,
    sys::fmi2Boolean,
    sys::fmi2Boolean,
) -> sys::fmi2Component = fmi2Instantiate;
// The callback function pointer types are structural, so these identities must hold.
const _: fn(sys::fmi2CallbackLogger) -> diffdrive::fmi2::types::fmi2CallbackLogger = |f| f;
const _: fn(sys::fmi2CallbackAllocateMemory) -> diffdrive::fmi2::types::fmi2CallbackAllocateMemory =
    |f| f;
const _: fn(sys::fmi2CallbackFreeMemory) -> diffdrive::fmi2::types::fmi2CallbackFreeMemory = |f| f;
const _: fn(sys::fmi2StepFinished) -> diffdrive::fmi2::types::fmi2StepFinished = |f| f;
const _: sys::fmi2FreeInstanceTYPE = Some(fmi2FreeInstance);
const _: sys::fmi2SetupExperimentTYPE = Some(fmi2SetupExperiment);
const _: sys::fmi2EnterInitializationModeTYPE = Some(fmi2EnterInitializationMode);
const _: sys::fmi2ExitInitializationModeTYPE = Some(fmi2ExitInitializationMode);
const _: sys::fmi2TerminateTYPE = Some(fmi2Terminate);
const _: sys::fmi2ResetTYPE = Some(fmi2Reset);
const _: sys::fmi2GetRealTYPE = Some(fmi2GetReal);
const _: sys::fmi2GetIntegerTYPE = Some(fmi2GetInteger);
const _: sys::fmi2GetBooleanTYPE = Some(fmi2GetBoolean);
const _: sys::fmi2GetStringTYPE = Some(fmi2GetString);
const _: sys::fmi2SetRealTYPE = Some(fmi2SetReal);
const _: sys::fmi2SetIntegerTYPE = Some(fmi2SetInteger);
const _: sys::fmi2SetBooleanTYPE = Some(fmi2SetBoolean);
const _: sys::fmi2SetStringTYPE = Some(fmi2SetString);
const _: sys::fmi2GetFMUstateTYPE = Some(fmi2GetFMUstate);
const _: sys::fmi2SetFMUstateTYPE = Some(fmi2SetFMUstate);
const _: sys::fmi2FreeFMUstateTYPE = Some(fmi2FreeFMUstate);
const _: sys::fmi2SerializedFMUstateSizeTYPE = Some(fmi2SerializedFMUstateSize);
const _: sys::fmi2SerializeFMUstateTYPE = Some(fmi2SerializeFMUstate);
const _: sys::fmi2DeSerializeFMUstateTYPE = Some(fmi2DeSerializeFMUstate);
const _: sys::fmi2GetDirectionalDerivativeTYPE = Some(fmi2GetDirectionalDerivative);
const _: sys::fmi2SetRealInputDerivativesTYPE = Some(fmi2SetRealInputDerivatives);
const _: sys::fmi2GetRealOutputDerivativesTYPE = Some(fmi2GetRealOutputDerivatives);
const _: sys::fmi2DoStepTYPE = Some(fmi2DoStep);
const _: sys::fmi2CancelStepTYPE = Some(fmi2CancelStep);
const _: sys::fmi2GetStatusTYPE = Some(fmi2GetStatus);
const _: sys::fmi2GetRealStatusTYPE = Some(fmi2GetRealStatus);
const _: sys::fmi2GetIntegerStatusTYPE = Some(fmi2GetIntegerStatus);
const _: sys::fmi2GetBooleanStatusTYPE = Some(fmi2GetBooleanStatus);
const _: sys::fmi2GetStringStatusTYPE = Some(fmi2GetStringStatus);
const _: sys::fmi2EnterEventModeTYPE = Some(fmi2EnterEventMode);
// The event-info struct is nominal too: its layout is checked in the test below.
const _: unsafe extern "C" fn(
    sys::fmi2Component,
    *mut diffdrive::fmi2::types::fmi2EventInfo,
) -> sys::fmi2Status = fmi2NewDiscreteStates;
const _: sys::fmi2EnterContinuousTimeModeTYPE = Some(fmi2EnterContinuousTimeMode);
const _: sys::fmi2CompletedIntegratorStepTYPE = Some(fmi2CompletedIntegratorStep);
const _: sys::fmi2SetTimeTYPE = Some(fmi2SetTime);
const _: sys::fmi2SetContinuousStatesTYPE = Some(fmi2SetContinuousStates);
const _: sys::fmi2GetDerivativesTYPE = Some(fmi2GetDerivatives);
const _: sys::fmi2GetEventIndicatorsTYPE = Some(fmi2GetEventIndicators);
const _: sys::fmi2GetContinuousStatesTYPE = Some(fmi2GetContinuousStates);
const _: sys::fmi2GetNominalsOfContinuousStatesTYPE = Some(fmi2GetNominalsOfContinuousStates);

/// The hand-written callback struct has the header's layout.
#[test]
fn callback_struct_matches_the_header() {
    use std::mem::{align_of, offset_of, size_of};
    type Ours = diffdrive::fmi2::types::fmi2CallbackFunctions;
    type Theirs = sys::fmi2CallbackFunctions;
    assert_eq!(size_of::<Ours>(), size_of::<Theirs>());
    assert_eq!(align_of::<Ours>(), align_of::<Theirs>());
    assert_eq!(
        offset_of!(Ours, componentEnvironment),
        offset_of!(Theirs, componentEnvironment)
    );
    assert_eq!(offset_of!(Ours, logger), offset_of!(Theirs, logger));
    assert_eq!(
        offset_of!(Ours, allocateMemory),
        offset_of!(Theirs, allocateMemory)
    );
    assert_eq!(offset_of!(Ours, freeMemory), offset_of!(Theirs, freeMemory));
    assert_eq!(
        offset_of!(Ours, stepFinished),
        offset_of!(Theirs, stepFinished)
    );
    use diffdrive::fmi2::types as ours;
    let statuses = [
        ours::fmi2OK,
        ours::fmi2Warning,
        ours::fmi2Discard,
        ours::fmi2Error,
        ours::fmi2Fatal,
        ours::fmi2Pending,
    ];
    let theirs = [
        sys::fmi2Status_fmi2OK,
        sys::fmi2Status_fmi2Warning,
        sys::fmi2Status_fmi2Discard,
        sys::fmi2Status_fmi2Error,
        sys::fmi2Status_fmi2Fatal,
        sys::fmi2Status_fmi2Pending,
    ];
    assert_eq!(statuses, theirs);
    assert_eq!(ours::fmi2CoSimulation, sys::fmi2Type_fmi2CoSimulation);
    assert_eq!(ours::fmi2ModelExchange, sys::fmi2Type_fmi2ModelExchange);
    assert_eq!(
        [
            ours::fmi2DoStepStatus,
            ours::fmi2PendingStatus,
            ours::fmi2LastSuccessfulTime,
            ours::fmi2Terminated
        ],
        [
            sys::fmi2StatusKind_fmi2DoStepStatus,
            sys::fmi2StatusKind_fmi2PendingStatus,
            sys::fmi2StatusKind_fmi2LastSuccessfulTime,
            sys::fmi2StatusKind_fmi2Terminated
        ]
    );
}

/// The hand-written event-info struct of fmi2NewDiscreteStates has the header's layout.
#[test]
fn event_info_struct_matches_the_header() {
    use std::mem::{align_of, offset_of, size_of};
    type Ours = diffdrive::fmi2::types::fmi2EventInfo;
    type Theirs = sys::fmi2EventInfo;
    assert_eq!(size_of::<Ours>(), size_of::<Theirs>());
    assert_eq!(align_of::<Ours>(), align_of::<Theirs>());
    assert_eq!(
        [
            offset_of!(Ours, newDiscreteStatesNeeded),
            offset_of!(Ours, terminateSimulation),
            offset_of!(Ours, nominalsOfContinuousStatesChanged),
            offset_of!(Ours, valuesOfContinuousStatesChanged),
            offset_of!(Ours, nextEventTimeDefined),
            offset_of!(Ours, nextEventTime),
        ],
        [
            offset_of!(Theirs, newDiscreteStatesNeeded),
            offset_of!(Theirs, terminateSimulation),
            offset_of!(Theirs, nominalsOfContinuousStatesChanged),
            offset_of!(Theirs, valuesOfContinuousStatesChanged),
            offset_of!(Theirs, nextEventTimeDefined),
            offset_of!(Theirs, nextEventTime),
        ]
    );
}
