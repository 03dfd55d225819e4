"""Non-smooth dynamics analysis: Lyapunov spectra, stroboscopic map / periodic orbits /
Floquet multipliers, bifurcation sweeps (see the submodules)."""
