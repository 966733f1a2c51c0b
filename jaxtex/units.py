"""Unit conversions at the input and output edges. Inside jaxtex everything is SI.

Textile units: titer in tex (g/km), thread density in 1/cm, roving tensile slope in
cN/tex (force per titer per unit strain), areal weight in g/m^2, literature stiffness
in Pa*mm (= 1e-3 N/m).
"""

TEX_TO_KG_PER_M = 1e-6  # 1 tex = 1 g / 1000 m
PER_CM_TO_PER_M = 100.0
CN_PER_TEX_TO_N_PER_TEX = 1e-2
PA_MM_TO_N_PER_M = 1e-3
N_PER_M_TO_PA_MM = 1e3
G_PER_M2_TO_KG_PER_M2 = 1e-3
G_PER_CM3_TO_KG_PER_M3 = 1e3
MM_TO_M = 1e-3
M_TO_MM = 1e3


def tensile_stiffness_N(slope_cN_per_tex: float, titer_tex: float) -> float:
    """Axial stiffness EA in N of a roving from its tensile slope and titer."""
    return slope_cN_per_tex * CN_PER_TEX_TO_N_PER_TEX * titer_tex


def parse_length(value, name: str = "length") -> float:
    """Length in m from a number or a string with unit: "5mm", "0.005", "1cm", "0.45 m".

    Raises :class:`jaxtex.errors.JaxtexError` (one line naming ``name``) unless it is a
    finite positive length.
    """
    import math

    from jaxtex.errors import JaxtexError

    if isinstance(value, (int, float)) and not isinstance(value, bool):
        v = float(value)
    else:
        s = str(value).strip().lower().replace(" ", "")
        scale = 1.0
        for unit, f in (("mm", MM_TO_M), ("cm", 1e-2), ("m", 1.0)):
            if s.endswith(unit):
                s, scale = s[: -len(unit)], f
                break
        try:
            v = float(s) * scale
        except ValueError:
            raise JaxtexError(f"{name} must be a length like '5mm', '0.005' or '1cm', "
                              f"got {value!r}") from None
    if not (math.isfinite(v) and v > 0):
        raise JaxtexError(f"{name} must be a positive length, got {value!r}")
    return v
