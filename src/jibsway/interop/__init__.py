"""Taking the crane elsewhere: python-control systems and FMI co-simulation units.

* :func:`jibsway.interop.control.plant_iosystem`: a scenario's plant as a
  ``control.NonlinearIOSystem`` (needs the ``control`` extra), and
  :func:`jibsway.interop.control.zoh_response`, its time response with the engine's
  zero-order hold on the inputs (``input_output_response`` interpolates them linearly).
* :func:`jibsway.interop.fmu.export_fmu` and ``jibsway export-fmu``: the plant as an
  FMI 2.0 co-simulation FMU (needs the ``fmu`` extra to build; the FMU needs only Python
  and numpy to run).

Both are built on :mod:`jibsway.interop.plant`, the plant's right-hand side composed
from the model's public kernels.  Nothing here is imported by ``import jibsway``.
"""
