//! The InverseNeuralController FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::units::neural::InverseNeuralController);
