//! The PostureNavigator FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmu_models::posture_navigator::PostureNavigator);
