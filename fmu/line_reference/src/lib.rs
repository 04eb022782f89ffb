//! The LineReference FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmus::line_reference::LineReference);
