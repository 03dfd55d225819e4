"""Figures, one module per concern (matplotlib, Agg backend); compute modules draw nothing.

- ``runs``: angles against time, phase portraits of a simulated run;
- ``residuals``: residual series, whiteness, residual against state bins;
- ``identification``: model against data per run, residual series, the decaying run (Fig. 5);
- ``analysis``: running Lyapunov estimates, bifurcation diagrams.
"""
