//! The PiWheelController FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmu_models::pi_wheel_controller::PiWheelController);
