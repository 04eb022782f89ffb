//! The LineReference FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmu_models::line_reference::LineReference);
