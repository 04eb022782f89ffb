//! The PostureNavigator FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmus::posture_navigator::PostureNavigator);
