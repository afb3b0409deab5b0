"""Enumerations of the paper's discrete quantities, shared by the algorithms and the wire.

- `TissueState`: the four states S1..S4 of the circular HMM (Table I, Fig. 4). Only S3 (TT)
  means interaction with tissue (T_i = 1); S2 and S4 are the transition states.
- `Observation`: the eleven observation symbols e1..e11 (Table II).
- `FusionCase`: the three cases of Fig. 3 for the fulcrum estimate (eqs. 6-7).
- `DiagnosticLevel`: the levels of `diagnostic_msgs/DiagnosticStatus`.

Every value is the 0-based index used by arrays (the rows of the HMM's A and B, hmmlearn's state
and symbol indices): `TissueState.NT == 0` is the paper's S1, `Observation.V == 0` is e1. The
paper's 1-based name is `member.symbol` ("S1", "e1"); its abbreviation (the one Tables I and II
print, and the one used on the wire) is `member.abbrev`; `member.description` is the table's text.

Pure Python: importable by algorithms without ROS.
"""

from collections.abc import Sequence
from enum import IntEnum


class TissueState(IntEnum):
    """HMM states of Table I (value = 0-based state index; S_{value+1} in the paper)."""

    NT = 0
    NTT = 1
    TT = 2
    NNTT = 3

    @property
    def symbol(self) -> str:
        """The paper's name: "S1" .. "S4"."""
        return f"S{self.value + 1}"

    @property
    def abbrev(self) -> str:
        """Table I abbreviation: "NT", "NTT", "TT", "NNTT"."""
        return self.name

    @property
    def description(self) -> str:
        """Table I description."""
        return _STATE_DESCRIPTION[self]

    @property
    def touching(self) -> bool:
        """T_i of Table I: True only in S3 (TT)."""
        return self is TissueState.TT

    @classmethod
    def from_abbrev(cls, abbrev: str) -> "TissueState":
        try:
            return cls[abbrev]
        except KeyError:
            raise ValueError(f"tissue state: unknown abbreviation {abbrev!r}") from None


_STATE_DESCRIPTION = {
    TissueState.NT: "Not touching tissue",
    TissueState.NTT: "Near to touch tissue",
    TissueState.TT: "Touching tissue",
    TissueState.NNTT: "Near to not touch tissue",
}


class Observation(IntEnum):
    """Observation symbols of Table II (value = 0-based symbol index; e_{value+1} in the paper).

    F_v is the force along the shaft ("vertical": the tip moving in or out), F_h the magnitude of
    the force in the plane perpendicular to the shaft, F_t the magnitude of the whole force. The
    paper prints the "lower force" band as "F_min > F > F_max", a typo for F_min < F < F_max.
    """

    V = 0
    VF_PLUS = 1
    VF_MINUS = 2
    H = 3
    HF_PLUS = 4
    HF_MINUS = 5
    Q = 6
    QF_PLUS = 7
    QF_MINUS = 8
    O = 9  # the paper's name for "tip opened"
    C = 10

    @property
    def symbol(self) -> str:
        """The paper's name: "e1" .. "e11"."""
        return f"e{self.value + 1}"

    @property
    def abbrev(self) -> str:
        """Table II abbreviation: "V", "Vf+", "Vf-", ... "O", "C"."""
        return _OBSERVATION_ROWS[self][0]

    @property
    def description(self) -> str:
        """Table II description (band typo corrected, see the class docstring)."""
        return _OBSERVATION_ROWS[self][1]

    @classmethod
    def from_abbrev(cls, abbrev: str) -> "Observation":
        try:
            return _OBSERVATION_BY_ABBREV[abbrev]
        except KeyError:
            raise ValueError(f"observation: unknown abbreviation {abbrev!r}") from None


_OBSERVATION_ROWS = {
    Observation.V: ("V", "Vertical movement without force (F_v < F_min)"),
    Observation.VF_PLUS: ("Vf+", "Vertical movement with higher force (F_v > F_max)"),
    Observation.VF_MINUS: ("Vf-", "Vertical movement with lower force (F_min < F_v < F_max)"),
    Observation.H: ("H", "Horizontal movement without force (F_h < F_min)"),
    Observation.HF_PLUS: ("Hf+", "Horizontal movement with higher force (F_h > F_max)"),
    Observation.HF_MINUS: ("Hf-", "Horizontal movement with lower force (F_min < F_h < F_max)"),
    Observation.Q: ("Q", "No movement without force (F_t < F_min)"),
    Observation.QF_PLUS: ("Qf+", "No movement with higher force (F_t > F_max)"),
    Observation.QF_MINUS: ("Qf-", "No movement with lower force (F_min < F_t < F_max)"),
    Observation.O: ("O", "Instrument tip opened"),
    Observation.C: ("C", "Instrument tip closed"),
}
_OBSERVATION_BY_ABBREV = {row[0]: obs for obs, row in _OBSERVATION_ROWS.items()}

#: Wire names of the tissue messages, in index order (see convert.py).
STATE_ABBREVS = tuple(s.abbrev for s in TissueState)
OBSERVATION_ABBREVS = tuple(e.abbrev for e in Observation)


class FusionCase(IntEnum):
    """The cases of Fig. 3 that select the fulcrum update (eqs. 6-7).

    With two arms, as in the paper: (a) both instruments free of tissue, fuse both measurements;
    (b) one touching, update with the other arm alone; (c) both touching, predict only and keep the
    previous estimate. With N arms the same rule reads: (a) every arm free, (b) some arm touching
    and at least one free (update with the free ones), (c) every arm touching.
    """

    FUSE_ALL = 0
    FUSE_FREE = 1
    HOLD = 2

    @property
    def figure(self) -> str:
        """Where the paper draws it: "Fig. 3(a)" .. "Fig. 3(c)"."""
        return f"Fig. 3({'abc'[self.value]})"

    @property
    def abbrev(self) -> str:
        """Wire name: "fuse_all", "fuse_free", "hold"."""
        return self.name.lower()

    @property
    def description(self) -> str:
        return _CASE_DESCRIPTION[self]

    @classmethod
    def from_touching(cls, touching: Sequence[bool]) -> "FusionCase":
        """The case for the arms' tissue contact flags (one per arm, T_i of Table I)."""
        flags = [bool(t) for t in touching]
        if not flags:
            raise ValueError("touching: expected one flag per arm, got none")
        if not any(flags):
            return cls.FUSE_ALL
        if all(flags):
            return cls.HOLD
        return cls.FUSE_FREE

    @classmethod
    def from_abbrev(cls, abbrev: str) -> "FusionCase":
        try:
            return cls[abbrev.upper()]
        except KeyError:
            raise ValueError(f"fusion case: unknown name {abbrev!r}") from None


_CASE_DESCRIPTION = {
    FusionCase.FUSE_ALL: "No instrument touches tissue: fuse every arm's measurement",
    FusionCase.FUSE_FREE: "Some instrument touches tissue: update with the free arms only",
    FusionCase.HOLD: "Every instrument touches tissue: keep the previous estimate",
}

CASE_ABBREVS = tuple(c.abbrev for c in FusionCase)


class DiagnosticLevel(IntEnum):
    """`diagnostic_msgs/DiagnosticStatus` levels (the message carries them as one byte)."""

    OK = 0
    WARN = 1
    ERROR = 2
    STALE = 3


__all__ = [
    "TissueState",
    "Observation",
    "FusionCase",
    "DiagnosticLevel",
    "STATE_ABBREVS",
    "OBSERVATION_ABBREVS",
    "CASE_ABBREVS",
]
