"""Drive asymmetry: the square wave's two levels q + dq and -(q - dq) [N m].

    M_e = q u + dq |u|      dq [N m]

It lives in the forcing block (``forcing.asymmetry_nm``), not under ``effects:``.
"""

from __future__ import annotations

from typing import Any

from .base import Coefficient, Effect


class ForcingAsymmetry(Effect):
    name = "forcing_asymmetry"
    offer_order = 70
    key = "channel"
    global_term = True
    equation = "M_e = q u + dq |u|"
    drives = ("square",)
    spec = None
    coefficients = (Coefficient("dq", "N m", "asymmetry_nm", None, lower=-1.0, upper=1.0, scale=1e-2,
                                group="forcing"),)

    def declared(self, cfg: Any) -> list[tuple[int, dict[str, float]]]:
        dq = float(getattr(cfg.model.forcing, "asymmetry_nm", 0.0))
        return [(1, {"dq": dq})] if dq else []

    def yaml_block(self, values: dict[str, float], indices: list[int], n: int) -> None:
        return None  # written into the forcing block (``ident.model_yaml``)
