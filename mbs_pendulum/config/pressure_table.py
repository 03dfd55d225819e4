"""Reader of a recorded cylinder-pressure table (``loads: gas: pressure_table: FILE.csv``).

The file is CSV: ``#`` comment lines and blank lines anywhere, then a header naming the
crank-angle column and the pressure column with its unit, one of

    crank_angle_deg,pressure_bar        # absolute pressure in bar (1 bar = 1e5 Pa)
    crank_angle_deg,pressure_pa         # absolute pressure in Pa

and one row per sample: the cycle phase theta [deg] of the four-stroke cycle (0 the
gas-exchange TDC, 360 the firing TDC, as ``analytic.gas_load``; ``firing_offset_deg`` maps the
crank angle onto it), increasing within [0, 720), and the absolute cylinder pressure there
(positive, at most 500 bar). A last row at 720 closes the cycle: it must repeat the pressure
of a first row at 0 (to 1e-6 relative) and is then dropped. Between rows, and across the
cycle's end, the pressure is interpolated linearly (``analytic.pressure_table``). Inside, SI:
theta [rad], p [Pa]. Every defect is a ``DataError`` naming the file, line and column.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from analytic.pressure_table import PressureTable

from ..data import _parse_float
from ..errors import DataError

ANGLE = "crank_angle_deg"
#: the pressure columns and their factors to Pa
PRESSURE_UNITS = {"pressure_bar": 1e5, "pressure_pa": 1.0}
MAX_PRESSURE_PA = 5e7
#: agreement of the closing row's pressure with the first row's (relative)
CLOSE_RTOL = 1e-6


def read_pressure_table(path: str | Path) -> PressureTable:
    """The table of ``path`` (module docstring), in rad and Pa."""
    path = Path(path)
    file = str(path)
    if not path.is_file():
        raise DataError(file, "file does not exist")
    try:
        lines = path.read_text().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise DataError(file, f"cannot be read ({exc})") from None
    rows = [(k, raw) for k, raw in enumerate(lines, start=1) if raw.strip() and not raw.strip().startswith("#")]
    if not rows:
        raise DataError(file, "no header row")
    head_line, head = rows[0]
    header = [h.strip() for h in head.split(",")]
    units = [h for h in header if h in PRESSURE_UNITS]
    if len(header) != 2 or ANGLE not in header or len(units) != 1:
        raise DataError(file, f"the header must be '{ANGLE},pressure_bar' or '{ANGLE},pressure_pa' (got "
                        f"'{head.strip()}')", head_line)
    unit = units[0]
    ia, ip = header.index(ANGLE), header.index(unit)
    theta, pressure, where = [], [], []
    for k, raw in rows[1:]:
        cells = raw.split(",")
        if len(cells) != 2:
            raise DataError(file, f"has {len(cells)} fields, the header has 2", k)
        a = _parse_float(cells[ia], file, k, ANGLE)
        p = _parse_float(cells[ip], file, k, unit) * PRESSURE_UNITS[unit]
        if not 0.0 <= a <= 720.0:
            raise DataError(file, f"{a:g} deg is outside the cycle [0, 720]", k, ANGLE)
        if theta and a <= theta[-1]:
            raise DataError(file, f"{a:g} deg does not increase (previous {theta[-1]:g})", k, ANGLE)
        if not 0.0 < p <= MAX_PRESSURE_PA:
            raise DataError(file, f"{p:g} Pa is not an absolute pressure in (0, 500 bar]", k, unit)
        theta.append(a)
        pressure.append(p)
        where.append(k)
    if theta and theta[-1] == 720.0:  # the closing row
        if theta[0] != 0.0:
            raise DataError(file, f"720 deg is the cycle's 0 deg: it closes the cycle only after a first row at 0 "
                            f"(the first is at {theta[0]:g})", where[-1], ANGLE)
        if abs(pressure[-1] - pressure[0]) > CLOSE_RTOL * pressure[0]:
            raise DataError(file, f"closes the cycle at {theta[-1]:g} deg with {pressure[-1]:g} Pa, but the first "
                            f"row has {pressure[0]:g} Pa (the table is periodic)", where[-1], unit)
        theta, pressure = theta[:-1], pressure[:-1]
    if len(theta) < 3:
        raise DataError(file, f"{len(theta)} samples of the cycle: at least 3 needed")
    try:
        return PressureTable(np.radians(theta), np.array(pressure))
    except ValueError as exc:
        raise DataError(file, str(exc).removeprefix("pressure table: ")) from None
