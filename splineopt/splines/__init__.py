"""The mathematics of the spline engines: persistent storage, the algebraic (cubic Hermite), B-spline
and trigonometric kernels, and the pieces that replace segments.  Works on arrays; imports no other room
of the package (only :mod:`splineopt.errors` and :mod:`splineopt._validation`)."""
