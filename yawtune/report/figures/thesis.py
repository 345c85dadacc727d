"""One function per reproduced thesis figure (Abb. 8 … 45/46), each the title of
:data:`TITLES` over one of the plots."""

from __future__ import annotations

from ..titles import TITLES
from .common import color_of, finish, new_figure
from .plots import calibration_figure, gyro_drift_figure, heading_figure, mean_filter_figure, motor_noise_figure


def abb8(t, yaw_gyro, caption: str):
    """Abb. 8: the unfiltered yaw (n,) deg at rest over t (n,) s."""
    return gyro_drift_figure(t, yaw_gyro, caption, TITLES["8"])


def abb12_13(t, mag, t_on: float, caption: str):
    """Abb. 12/13: magnetometer (n, 3) G, motors on at ``t_on`` s, noise change with fits."""
    return motor_noise_figure(t, mag, t_on, caption)


def _two_panels(title: str, panels, label: str, caption: str):
    """Two stacked heading panels with their own time axes: panels [(t, yaw, truth, events)]
    with t (n,) s, yaw/truth (n,) deg, events [(label, t0, t1, colour)] shaded."""
    fig, axes = new_figure(title, 2, sharex=False)
    for ax, (t, yaw, truth, events) in zip(axes, panels, strict=True):
        ax.plot(t, yaw, color=color_of(label.split(" ")[0]), lw=1.1, label=label, zorder=3)
        ax.plot(t, truth, color="k", ls="--", lw=0.9, label="truth", zorder=3)
        for ev_label, t0, t1, colour in events:
            ax.axvspan(t0, t1, color=colour, alpha=0.5, lw=0, label=ev_label)
        ax.set_ylabel("yaw angle [deg]")
        ax.set_xlabel("time t [s]")
        ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8, frameon=False)
        ax.grid(alpha=0.3)
    return finish(fig, caption)


def abb15_16(rest, disturbed, caption: str):
    """Abb. 15 (top) and 16 (bottom): the dcm heading at rest and with disturbances.
    rest = (t, yaw, truth); disturbed = (t, yaw, truth, events) with events
    [(label, t0, t1)]: a magnet shaded red, a screwdriver orange, as in the thesis."""
    ev = [(lab, a, b, "#ff9896" if "magnet" in lab else "#ffbb78") for lab, a, b in disturbed[3]]
    return _two_panels(TITLES["15/16"], [(*rest, []), (*disturbed[:3], ev)], "dcm (Pololu MinIMU-9 AHRS)", caption)


def abb17_18(rotations, disturbed, caption: str):
    """Analogues of Abb. 17 (top: rotations) and 18 (bottom: at rest with disturbances) with
    ``reject``: each (t, yaw, truth), t (n,) s, yaw/truth (n,) deg."""
    return _two_panels(TITLES["17/18"], [(*rotations, []), (*disturbed, [])], "reject", caption)


def abb30(t, mag_heading, caption: str):
    """Abb. 30: the raw magnetic heading through mean filters of 1, 50 and 100 samples."""
    return mean_filter_figure(t, mag_heading, (1, 50, 100), caption)


def abb31(t, series, mag, caption: str):
    """Abb. 31: series {label: (n,) deg}, magnetic angle (n,) deg on the left axis."""
    return heading_figure(TITLES["31"], t, series, mag=mag, caption=caption)


def abb32(t, series, mag, caption: str):
    return heading_figure(TITLES["32"], t, series, mag=mag, caption=caption)


def abb33(t, series, mag, caption: str):
    """Abb. 33: the magnetic angle on a right axis (§5.2.3)."""
    return heading_figure(TITLES["33"], t, series, mag=mag, mag_right=True, caption=caption)


def abb34(t, series, mag, caption: str):
    return heading_figure(TITLES["34"], t, series, mag=mag, caption=caption)


def abb35(t, series, mag, caption: str):
    return heading_figure(TITLES["35"], t, series, mag=mag, caption=caption)


def abb37(t, series, mag, modi, caption: str):
    """Abb. 37: with the filter "Modi" (n,) 0/1/2 as a strip under the angles."""
    return heading_figure(TITLES["37"], t, series, mag=mag, modi=modi, caption=caption)


def abb38(t, series, mag, caption: str):
    return heading_figure(TITLES["38"], t, series, mag=mag, caption=caption)


def abb39(t, series, mag, modi, events, caption: str):
    """Abb. 39: magnetic angle on a right axis, Modi strip, pliers/magnet intervals shaded."""
    return heading_figure(TITLES["39"], t, series, mag=mag, mag_right=True, modi=modi, events=events,
                          caption=caption)


def abb40(t, series, mag, caption: str):
    return heading_figure(TITLES["40"], t, series, mag=mag, caption=caption)


def abb41_42(t, yaw_gyro, mag_old, mag_current, caption: str):
    return calibration_figure(t, yaw_gyro, mag_old, mag_current, caption)


def abb44(t, series, mag, caption: str):
    return heading_figure(TITLES["44"], t, series, mag=mag, caption=caption)


def abb45_46(t, series, mag, modi, markers, caption: str):
    """Abb. 45/46 in one: flight, landing and the alignment marked [(t, label)], Modi strip."""
    return heading_figure(TITLES["45/46"], t, series, mag=mag, modi=modi, markers=markers, caption=caption)
