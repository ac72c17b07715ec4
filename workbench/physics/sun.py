"""Sun geometry at the Plataforma Solar de Almería (PSA), via pvlib.

ACUREX collectors track the sun about one horizontal axis aligned West–East (axis azimuth
90°), so the incidence angle on the aperture follows from the solar position and pvlib's
single-axis tracking model. Times are local (Europe/Madrid).

Examples
--------
>>> t = local_times("2002-07-17", np.array([13.5 * 3600]))
>>> bool(np.cos(incidence_rad(t))[0] > 0.9)  # near solar noon in July the beam is almost normal
True
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    import pvlib

__all__ = ["Site", "PSA", "local_times", "solar_position", "incidence_rad", "clear_sky_dni_w_m2"]


@dataclass(frozen=True)
class Site:
    """A solar site.

    Attributes
    ----------
    latitude_deg, longitude_deg : float
        Geographic position [°]; PSA: 37.0909 N, 2.3581 W (Cardoso et al.).
    altitude_m : float
        Altitude above sea level [m]; PSA about 500 m.
    timezone : str
        IANA time zone of the local clock.
    axis_azimuth_deg : float
        Azimuth of the tracking axis [°], 90 = West–East.
    """

    latitude_deg: float = 37.0909
    longitude_deg: float = -2.3581
    altitude_m: float = 500.0
    timezone: str = "Europe/Madrid"
    axis_azimuth_deg: float = 90.0

    def location(self) -> pvlib.location.Location:
        """The site as a pvlib location."""
        import pvlib  # on first use: a command that needs no sun does not pay pvlib's import

        return pvlib.location.Location(
            self.latitude_deg, self.longitude_deg, tz=self.timezone, altitude=self.altitude_m, name="PSA"
        )


PSA = Site()


def local_times(date: str, seconds_of_day: np.ndarray, site: Site = PSA) -> pd.DatetimeIndex:
    """Tz-aware timestamps of ``date`` (ISO, local) at the given seconds of the local day."""
    midnight = pd.Timestamp(date).tz_localize(site.timezone)
    return midnight + pd.to_timedelta(np.asarray(seconds_of_day, dtype=float), unit="s")


def solar_position(times: pd.DatetimeIndex, site: Site = PSA) -> pd.DataFrame:
    """pvlib's solar position at ``times`` (apparent zenith and elevation, azimuth [°], …),
    at the site's standard pressure: what :func:`incidence_rad` and
    :func:`clear_sky_dni_w_m2` compute it as when not given it.

    Examples
    --------
    >>> t = local_times("2002-07-17", np.array([13.5 * 3600]))
    >>> bool(solar_position(t)["apparent_elevation"].iloc[0] > 60.0)  # a July midday at 37° N
    True
    """
    return site.location().get_solarposition(times)


def incidence_rad(times: pd.DatetimeIndex, site: Site = PSA, position: pd.DataFrame | None = None) -> np.ndarray:
    """Incidence angle on a West–East single-axis tracker [rad]; π/2 when the sun is down.

    ``position`` is :func:`solar_position` at ``times`` when the caller has it already.
    """
    import pvlib  # on first use, as in Site.location

    sp = solar_position(times, site) if position is None else position
    trk = pvlib.tracking.singleaxis(
        sp["apparent_zenith"], sp["azimuth"], axis_tilt=0.0, axis_azimuth=site.axis_azimuth_deg,
        max_angle=90.0, backtrack=False,
    )
    aoi = np.deg2rad(np.asarray(trk["aoi"], dtype=float))
    up = np.asarray(sp["apparent_elevation"], dtype=float) > 0.0
    return np.where(up & np.isfinite(aoi), aoi, np.pi / 2)


def clear_sky_dni_w_m2(times: pd.DatetimeIndex, site: Site = PSA, linke_turbidity: float | None = None,
                       position: pd.DataFrame | None = None) -> np.ndarray:
    """Clear-sky direct normal irradiance [W/m²] by the Ineichen–Perez model.

    ``linke_turbidity`` None takes pvlib's monthly climatology for the site; ``position`` is
    :func:`solar_position` at ``times`` when the caller has it already (pvlib computes the
    same one otherwise).
    """
    loc = site.location()
    extra = {} if linke_turbidity is None else {"linke_turbidity": linke_turbidity}
    cs = loc.get_clearsky(times, model="ineichen", solar_position=position, **extra)
    return np.maximum(np.asarray(cs["dni"], dtype=float), 0.0)
