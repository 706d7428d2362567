"""The shipped movements: :data:`PRESETS` by name, each a :class:`FlightSpec` builder.

``half-twist`` is the paper's synthetic sequence (Yeadon, Trewartha & Knight 2004);
``star-jump``, ``piked`` and ``twisting`` stand in for its three video movements (see
``docs/formats.md``). Angles in degrees, pelvis ranges in metres.
"""

from __future__ import annotations

from ..io.toml import InputError
from .profiles import FlightSpec, Profile, ramp


def _pair(name: str, profile: Profile) -> dict:
    return {f"l_{name}": profile, f"r_{name}": profile}


def half_twist() -> FlightSpec:
    """The paper's synthetic half-twisting forward somersault (11 frames, 10 variables).

    Ranges (pelvis): vertical 790 mm, A-P 980 mm, lateral 10 mm; somersault 282 deg,
    tilt 6 deg, twist 175 deg; both arm abductions 130 deg (overhead 170 -> 40 deg, up to
    ~70 deg per frame); both thigh elevations 40 deg (a brief pike). Toes pointed; all other
    variables stay 0.
    """
    prof = {
        "somersault": ramp(0.0, 1.0, 0.0, 282.0, "linear"),
        "tilt": ramp(0.3, 0.65, 0.0, 6.0),
        "twist": ramp(0.4, 0.95, 0.0, 175.0),
        **_pair("arm_abduction", ramp(0.15, 0.5, 170.0, 40.0)),
        **_pair("thigh_elevation", Profile(((0.0, 0.0), (0.3, 40.0), (0.6, 0.0)))),
    }
    return FlightSpec("half-twist", 11, 12.5, prof, (0.0, 0.0, 1.3), (0.0, 0.0, None),
                      {"pelvis_vertical": 0.79, "pelvis_ap": 0.98, "pelvis_lateral": 0.010},
                      description=half_twist.__doc__.split("\n")[0])  # fmt: skip


def star_jump() -> FlightSpec:
    """Star jump: 37 fields at 50 Hz, 15 variables (6 pelvis; arm abduction, elbow flexion,
    thigh abduction and knee flexion on both sides; abdomen flexion)."""
    prof = {
        "somersault": ramp(0.0, 1.0, -3.0, 6.0), "tilt": ramp(0.2, 0.8, 0.0, 2.0),
        "twist": ramp(0.1, 0.9, 0.0, 5.0),
        "abdomen_flexion": Profile(((0.0, 5.0), (0.45, 0.0), (1.0, 10.0))),
        **_pair("arm_abduction", Profile(((0.0, 20.0), (0.45, 160.0), (0.95, 20.0)))),
        **_pair("forearm_elevation", Profile(((0.0, 15.0), (0.45, 0.0), (0.95, 15.0)))),
        **_pair("thigh_abduction", Profile(((0.05, 0.0), (0.45, 45.0), (0.9, 0.0)))),
        **_pair("calf_elevation", Profile(((0.0, 10.0), (0.3, 0.0), (0.8, 0.0), (1.0, 20.0)))),
    }  # fmt: skip
    return FlightSpec("star-jump", 37, 50.0, prof, (0.0, 0.0, 1.1), (0.3, 0.02, None),
                      description=star_jump.__doc__.split("\n")[0])  # fmt: skip


def piked() -> FlightSpec:
    """Piked forward somersault: 43 fields at 50 Hz, 20 variables (6 pelvis; abdomen and
    head flexion; arm elevation and abduction, elbow, hip, knee and ankle flexion on both
    sides)."""
    prof = {
        "somersault": ramp(0.0, 1.0, 0.0, 330.0, "cosine"), "tilt": ramp(0.1, 0.9, 0.0, 3.0),
        "twist": ramp(0.1, 0.9, 0.0, -4.0),
        "abdomen_flexion": Profile(((0.0, 0.0), (0.35, 25.0), (0.8, 0.0))),
        "head_flexion": Profile(((0.0, 0.0), (0.35, 30.0), (0.85, 0.0))),
        **_pair("arm_elevation", Profile(((0.0, 170.0), (0.35, 60.0), (0.85, 90.0)))),
        **_pair("arm_abduction", Profile(((0.0, 10.0), (0.35, 20.0), (0.85, 30.0)))),
        **_pair("forearm_elevation", Profile(((0.0, 0.0), (0.35, 20.0), (0.85, 0.0)))),
        **_pair("thigh_elevation", Profile(((0.0, 0.0), (0.35, 110.0), (0.8, 10.0)))),
        **_pair("calf_elevation", Profile(((0.0, 0.0), (0.35, 5.0), (0.8, 0.0), (1.0, 20.0)))),
        **_pair("foot_elevation", Profile(((0.0, 0.0), (0.8, 0.0), (1.0, 30.0)))),
    }  # fmt: skip
    return FlightSpec("piked", 43, 50.0, prof, (0.0, 0.0, 1.15), (1.2, 0.0, None),
                      description=piked.__doc__.split("\n")[0])  # fmt: skip


def twisting() -> FlightSpec:
    """Half-twisting forward somersault: 45 fields at 50 Hz, 14 variables (6 pelvis; arm
    abduction and elevation, hip flexion on both sides; abdomen and head flexion)."""
    prof = {
        "somersault": ramp(0.0, 1.0, 0.0, 320.0, "linear"),
        "tilt": Profile(((0.15, 0.0), (0.5, 8.0), (0.9, 2.0))),
        "twist": ramp(0.25, 0.85, 0.0, 180.0),
        "abdomen_flexion": Profile(((0.0, 0.0), (0.2, 15.0), (0.5, 0.0))),
        "head_flexion": Profile(((0.0, 0.0), (0.2, 20.0), (0.6, 0.0))),
        "l_arm_abduction": Profile(((0.05, 170.0), (0.4, 20.0), (0.9, 60.0))),
        "r_arm_abduction": Profile(((0.05, 170.0), (0.45, 15.0), (0.9, 60.0))),
        **_pair("arm_elevation", Profile(((0.0, 0.0), (0.3, 20.0), (0.7, 0.0)))),
        **_pair("thigh_elevation", Profile(((0.0, 0.0), (0.2, 25.0), (0.5, 0.0), (1.0, 20.0)))),
    }  # fmt: skip
    return FlightSpec("twisting", 45, 50.0, prof, (0.0, 0.0, 1.2), (1.0, 0.0, None),
                      description=twisting.__doc__.split("\n")[0])  # fmt: skip


#: Preset name -> FlightSpec builder.
PRESETS = {"half-twist": half_twist, "star-jump": star_jump, "piked": piked, "twisting": twisting}


def preset(name: str) -> FlightSpec:
    """The :class:`FlightSpec` of a preset; an unknown name is an :class:`InputError`."""
    if name not in PRESETS:
        raise InputError(f"--motion: unknown preset {name!r} (presets: {', '.join(PRESETS)})")
    return PRESETS[name]()
