"""Scores of a filling attempt, their clinical criteria and pass/repair/fail bands.

Computed by the exercise layer (fillsim.server.exercise.scoring) from the particle state;
read by the server, the client and the web view. Every score names the clinical
criterion it stands for, from the FDI criteria (Hickel et al., Clin Oral Investig 2007,
2010) or the modified USPHS (Ryge) criteria, and is graded in the band the exercise file
sets: pass ~ FDI 1-3 / USPHS Alpha-Bravo (clinically acceptable), repair ~ FDI 4,
fail ~ FDI 5 (replace) / USPHS Charlie-Delta. SI units (m, m^3, s, N, Pa).
"""

from __future__ import annotations

import enum

from pydantic import BaseModel, ConfigDict, Field, model_validator


class Band(enum.StrEnum):
    PASS = "pass"
    REPAIR = "repair"
    FAIL = "fail"


class Criterion(enum.StrEnum):
    """The clinical criterion a score stands for."""

    ANATOMIC_FORM = "FDI 2.3 occlusal contour / USPHS anatomic form"
    MARGINAL_ADAPTATION = "FDI 2.2 marginal adaptation / USPHS marginal adaptation"
    RADIOGRAPHIC = "FDI 2.5 radiographic examination (voids, gaps, overhangs)"
    APPROXIMAL_FORM = "FDI 2.4 approximal anatomical form (overhang, contour)"
    RETENTION = "FDI 2.1 fracture of material and retention (adequate cure)"
    TECHNIQUE = "placement technique (increment size, condensation, time)"


class BandLimits(BaseModel):
    """Where a score's bands change. For higher-is-better scores value >= pass_at passes,
    value >= repair_at needs repair, below fails; the other way round otherwise."""

    model_config = ConfigDict(extra="forbid")

    pass_at: float
    repair_at: float
    higher_is_better: bool = True

    @model_validator(mode="after")
    def _ordered(self) -> BandLimits:
        if self.higher_is_better and self.repair_at > self.pass_at:
            raise ValueError("repair_at must be <= pass_at when higher is better")
        if not self.higher_is_better and self.repair_at < self.pass_at:
            raise ValueError("repair_at must be >= pass_at when lower is better")
        return self

    def grade(self, value: float) -> Band:
        if self.higher_is_better:
            if value >= self.pass_at:
                return Band.PASS
            return Band.REPAIR if value >= self.repair_at else Band.FAIL
        if value <= self.pass_at:
            return Band.PASS
        return Band.REPAIR if value <= self.repair_at else Band.FAIL


# A ScoreItem unit that marks a fraction: people read it in per cent (the web's
# scores.js display() and `fillsim demo` show it so).
FRACTION_UNITS = ("1", "fraction")


class ScoreItem(BaseModel):
    """One graded score."""

    name: str
    value: float
    unit: str
    criterion: Criterion
    band: Band
    limits: BandLimits
    note: str = ""


class VoidStats(BaseModel):
    count: int = Field(ge=0)
    total_volume_m3: float = Field(ge=0)
    largest_volume_m3: float = Field(ge=0)


class IncrementScore(BaseModel):
    """One dispensed increment (layer), by its tag number."""

    number: int
    particles: int = Field(ge=0)
    thickness_m: float = Field(ge=0)
    exceeds_limit: bool
    cured_fraction: float = Field(ge=0, le=1)


class CondensationStats(BaseModel):
    """Instrument force against the material's clinical range over the attempt."""

    contact_time_s: float = Field(ge=0)
    mean_pressure_pa: float = Field(ge=0)
    peak_pressure_pa: float = Field(ge=0)
    peak_force_n: float = Field(ge=0)
    in_range_fraction: float = Field(ge=0, le=1)  # of contact time
    range_pa: tuple[float, float]
    excessive_events: int = Field(ge=0)


class Scores(BaseModel):
    """All scores of one attempt and the overall band (the worst graded item)."""

    cavity_volume_m3: float = Field(ge=0)
    fill_fraction: float = Field(ge=0, le=1)
    voids: VoidStats
    overfill_volume_m3: float = Field(ge=0)
    overhang_volume_m3: float = Field(ge=0)
    stray_particles: int = Field(ge=0)
    wall_adaptation: float = Field(ge=0, le=1)
    increments: list[IncrementScore]
    increments_over_limit: int = Field(ge=0)
    increment_limit_m: float = Field(gt=0)
    condensation: CondensationStats
    time_used_s: float = Field(ge=0)
    time_limit_s: float = Field(gt=0)
    items: list[ScoreItem]
    overall: Band

    def item(self, name: str) -> ScoreItem:
        for it in self.items:
            if it.name == name:
                return it
        raise KeyError(name)
