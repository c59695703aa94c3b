# Health residual of the measured loss against the model, per input-shaft sample that carries a
# measured output shaft (gearloss_core.analysis.health: two-sided CUSUM on the standardised residual).
# Units: W, s; CUSUM sums in units of the residual's propagated standard deviation.

std_msgs/Header header     # stamp of the input shaft sample

float64 measured_loss      # input_power - output_power from the measured shafts, W
float64 model_loss         # the model's total loss at this sample, W (NaN: no loss computed)
float64 residual           # measured_loss - model_loss, W (NaN: sample not used by the detector)
float64 sigma              # propagated 1-sigma uncertainty of the residual (torque sensors, speeds, model), W
float64 relative_residual  # smoothed residual / smoothed |model_loss|, - (e.g. 0.3 = 30 % excess loss)
float64 cusum_high         # CUSUM of excess loss (degradation), in sigma
float64 cusum_low          # CUSUM of loss below the model (sensor or model fault), in sigma
uint8 level                # LEVEL_OK, LEVEL_WARN or LEVEL_ERROR
float64 since              # header stamp at which the current level was entered, s since the epoch

uint8 LEVEL_OK = 0
uint8 LEVEL_WARN = 1
uint8 LEVEL_ERROR = 2
