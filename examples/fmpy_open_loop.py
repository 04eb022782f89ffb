"""Drive the packaged robot FMU with FMPy: 2 V on the right motor, 1.6 V on the left."""
import numpy as np
from fmpy import simulate_fmu

names = ['time', 'u_R', 'u_L', 'tau_zR', 'tau_zL']
inputs = np.array([(0.0, 2.0, 1.6, 0.0, 0.0), (10.0, 2.0, 1.6, 0.0, 0.0)],
                  dtype=[(n, np.float64) for n in names])
result = simulate_fmu('target/fmu/DiffDriveRobot.fmu', stop_time=3.0, output_interval=1e-3,
                      input=inputs, start_values={'phi0': 0.0},
                      output=['x', 'y', 'phi', 'v', 'i_R', 'i_L'])
print(f"after 3 s: x = {result['x'][-1]:.3f} m, y = {result['y'][-1]:.3f} m, "
      f"phi = {result['phi'][-1]:.3f} rad, v = {result['v'][-1]:.3f} m/s")
