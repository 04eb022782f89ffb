//! The InverseNeuralController FMU binary: the model type handed to the export macro.
diffdrive::export_fmu!(diffdrive::fmu_models::inverse_neural_controller::InverseNeuralController);
