//! The DiffDriveRobot FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmu_models::diffdrive_robot::DiffDriveRobot);
