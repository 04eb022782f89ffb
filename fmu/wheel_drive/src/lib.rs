//! The WheelDrive FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmus::wheel_drive::WheelDrive);
