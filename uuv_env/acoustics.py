"""Acoustic modem link physics: packet duration, propagation delay and range-dependent loss.

Pure numpy functions of arrays; nothing here draws random numbers. Where a decision is random
(is this packet lost?) the caller passes uniforms in [0, 1), typically from the counter-based
streams of ``uuv_env/rng.py``, so a channel can evaluate a whole batch of links (B, N, N) at once
and every environment keeps its own stream. Medium access (TDMA, ALOHA, half-duplex) lives in
``uuv_env/medium_access.py``; docs/model.md, section 8 gives the overview.

Loss model, from transmitted power to a lost packet:

1. **Path loss** (Stojanovic 2007, eq. 1-3): ``10 log10 A(l, f) = k 10 log10(l / 1 m)
   + (l / 1 km) 10 log10 a(f)`` with spreading factor ``k`` (1 cylindrical, 2 spherical, 1.5 the
   usual "practical" value) and Thorp's absorption, in dB/km with ``f`` in kHz::

       10 log10 a(f) = 0.11 f^2 / (1 + f^2) + 44 f^2 / (4100 + f^2) + 2.75e-4 f^2 + 0.003

2. **Ambient noise** (same source, eq. 5-6, after Coates), power spectral densities in
   dB re 1 uPa^2/Hz with ``f`` in kHz, shipping activity ``s`` in [0, 1] and wind ``w`` in m/s::

       turbulence  17 - 30 log10 f
       shipping    40 + 20 (s - 0.5) + 26 log10 f - 60 log10(f + 0.03)
       wind        50 + 7.5 sqrt(w) + 20 log10 f - 40 log10(f + 0.4)
       thermal    -15 + 20 log10 f

   summed as powers and taken at the carrier (flat over the band, a documented simplification).
3. **SNR** over the band ``B``: ``SNR = SL - 10 log10 A - (NL + 10 log10 B)`` (dB), and the
   energy per bit over the noise density ``Eb/N0 = SNR B / R`` for a bit rate ``R``.
4. **Bit error** for the modem's modulation (Proakis, *Digital Communications*, binary
   signalling): non-coherent binary FSK ``0.5 exp(-g / 2)`` (AWGN) or ``1 / (2 + g)`` (Rayleigh
   fading); coherent BPSK ``0.5 erfc(sqrt(g))`` (AWGN) or ``0.5 (1 - sqrt(g / (1 + g)))``
   (Rayleigh), with ``g = Eb/N0`` after a lumped ``margin_db`` (coding gain minus implementation
   loss, positive helps).
5. **Packet error**: independent bit errors over the payload, ``PER = 1 - (1 - BER)^bits``,
   combined with an optional range-independent floor (multipath, Doppler, anything the SNR
   chain does not describe): ``1 - (1 - floor) (1 - PER)``.

References:
    M. Stojanovic, "On the relationship between capacity and distance in an underwater acoustic
    communication channel", ACM SIGMOBILE Mobile Computing and Communications Review 11(4), 2007.
    L. Freitag, M. Grund, S. Singh, J. Partan, P. Koski, K. Ball, "The WHOI Micro-Modem: an
    acoustic communications and navigation system for multiple platforms", OCEANS 2005.
    J. G. Proakis, *Digital Communications*, McGraw-Hill (binary error probabilities).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = [
    "ModemParams",
    "MODEM_PRESETS",
    "MODULATIONS",
    "FADING",
    "packet_duration",
    "propagation_delay",
    "thorp_absorption_db_per_km",
    "path_loss_db",
    "noise_psd_db",
    "snr_db",
    "ebn0_db",
    "bit_error_rate",
    "packet_error_rate",
    "modem_packet_error_rate",
    "logistic_packet_error_rate",
    "calibrate_logistic",
    "packet_lost",
]

MODULATIONS = ("fsk", "psk")
FADING = ("awgn", "rayleigh")


@dataclass(frozen=True)
class ModemParams:
    """One acoustic modem's link budget and framing.

    Attributes:
        name: label.
        bit_rate: information bit rate R (bit/s).
        carrier_khz: carrier frequency f (kHz), where absorption and noise are evaluated.
        bandwidth_khz: signal bandwidth B (kHz).
        source_level_db: transmitted source level SL (dB re 1 uPa at 1 m).
        modulation: ``"fsk"`` (non-coherent binary FSK) or ``"psk"`` (coherent BPSK).
        fading: ``"awgn"`` or ``"rayleigh"`` bit-error formula.
        margin_db: coding gain minus implementation loss, added to Eb/N0 (dB).
        preamble_s: acquisition preamble and any fixed overhead per packet (s).
        payload_bits: bits of one message packet.
        spreading: spreading factor k of the path loss.
        shipping: shipping activity s in [0, 1] of the noise model.
        wind_speed: wind speed w (m/s) of the noise model.
        per_floor: range-independent packet-loss probability in [0, 1).
    """

    name: str
    bit_rate: float
    carrier_khz: float
    bandwidth_khz: float
    source_level_db: float
    modulation: str = "fsk"
    fading: str = "awgn"
    margin_db: float = 0.0
    preamble_s: float = 0.5
    payload_bits: int = 256
    spreading: float = 1.5
    shipping: float = 0.5
    wind_speed: float = 5.0
    per_floor: float = 0.0

    def __post_init__(self) -> None:
        positive = ("bit_rate", "carrier_khz", "bandwidth_khz", "payload_bits")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "modulation", "fading"):
                continue
            if not isinstance(value, (int, float)) or isinstance(value, bool) \
                    or not math.isfinite(value):
                raise ValueError(f"ModemParams.{f.name}={value!r}: expected a finite number")
            if f.name in positive and value <= 0:
                raise ValueError(f"ModemParams.{f.name}={value!r}: expected a positive value")
        if self.modulation not in MODULATIONS:
            raise ValueError(f"ModemParams.modulation={self.modulation!r}: expected one of {MODULATIONS}")
        if self.fading not in FADING:
            raise ValueError(f"ModemParams.fading={self.fading!r}: expected one of {FADING}")
        if self.preamble_s < 0 or self.wind_speed < 0:
            raise ValueError(f"ModemParams.preamble_s={self.preamble_s!r}, wind_speed="
                             f"{self.wind_speed!r}: expected non-negative values")
        if not 0.0 <= self.shipping <= 1.0:
            raise ValueError(f"ModemParams.shipping={self.shipping!r}: expected a value in [0, 1]")
        if not 0.0 < self.spreading <= 2.0:
            raise ValueError(f"ModemParams.spreading={self.spreading!r}: expected a value in (0, 2]")
        if not 0.0 <= self.per_floor < 1.0:
            raise ValueError(f"ModemParams.per_floor={self.per_floor!r}: expected a value in [0, 1)")

    @property
    def duration(self) -> float:
        """Time on air of one packet (s): ``packet_duration(payload_bits, bit_rate, preamble_s)``."""
        return float(packet_duration(self.payload_bits, self.bit_rate, self.preamble_s))


#: Two modem classes. Rates, band and frame sizes follow the WHOI Micro-Modem as described by
#: Freitag et al. (2005): a frequency-hopped FSK mode at 80 bit/s carrying 32-byte frames and
#: coherent PSK modes up to about 5 kbit/s, in a band of about 5 kHz around 25 kHz. The source
#: level (185 dB re 1 uPa at 1 m), the 0.5 s preamble, the 5 dB PSK margin and the noise settings
#: (s = 0.5, w = 5 m/s) are representative assumptions, not figures from that paper. With these
#: values the FSK packet of 256 bits lasts 3.7 s and the PSK one 0.55 s; their 50 % loss ranges
#: are printed by ``python -m uuv_env.acoustics``.
MODEM_PRESETS: dict[str, ModemParams] = {
    "micromodem_fsk": ModemParams(
        name="micromodem_fsk", bit_rate=80.0, carrier_khz=25.0, bandwidth_khz=5.0,
        source_level_db=185.0, modulation="fsk", fading="rayleigh", preamble_s=0.5,
        payload_bits=256),
    "psk_5k": ModemParams(
        name="psk_5k", bit_rate=5000.0, carrier_khz=25.0, bandwidth_khz=5.0,
        source_level_db=185.0, modulation="psk", fading="rayleigh", margin_db=5.0,
        preamble_s=0.5, payload_bits=256),
}


def packet_duration(payload_bits, bit_rate, preamble_s=0.0):
    """Time on air of one packet (s): ``preamble_s + payload_bits / bit_rate``."""
    return np.asarray(preamble_s, float) + np.asarray(payload_bits, float) / np.asarray(bit_rate, float)


def propagation_delay(distance, sound_speed: float = 1500.0):
    """One-way travel time (s) over ``distance`` (m) at ``sound_speed`` (m/s; sea water 1450-1540)."""
    if not sound_speed > 0:
        raise ValueError(f"sound_speed={sound_speed!r}: expected a positive speed in m/s")
    return np.asarray(distance, float) / sound_speed


def thorp_absorption_db_per_km(f_khz):
    """Thorp's absorption coefficient ``10 log10 a(f)`` (dB/km), ``f`` in kHz (Stojanovic 2007)."""
    f2 = np.asarray(f_khz, float) ** 2
    return 0.11 * f2 / (1.0 + f2) + 44.0 * f2 / (4100.0 + f2) + 2.75e-4 * f2 + 0.003


def path_loss_db(distance, f_khz, spreading: float = 1.5):
    """Transmission loss ``10 log10 A`` (dB) over ``distance`` (m), re 1 m: spreading + absorption.

    Distances below 1 m are treated as 1 m (the reference distance of the source level).
    """
    d = np.maximum(np.asarray(distance, float), 1.0)
    return spreading * 10.0 * np.log10(d) + (d / 1000.0) * thorp_absorption_db_per_km(f_khz)


def noise_psd_db(f_khz, shipping: float = 0.5, wind_speed: float = 5.0):
    """Ambient noise PSD (dB re 1 uPa^2/Hz): turbulence + shipping + wind + thermal (Stojanovic 2007)."""
    f = np.asarray(f_khz, float)
    lf = np.log10(f)
    turbulence = 17.0 - 30.0 * lf
    ships = 40.0 + 20.0 * (shipping - 0.5) + 26.0 * lf - 60.0 * np.log10(f + 0.03)
    wind = 50.0 + 7.5 * math.sqrt(wind_speed) + 20.0 * lf - 40.0 * np.log10(f + 0.4)
    thermal = -15.0 + 20.0 * lf
    total = sum(10.0 ** (x / 10.0) for x in (turbulence, ships, wind, thermal))
    return 10.0 * np.log10(total)


def snr_db(distance, modem: ModemParams):
    """Signal-to-noise ratio (dB) over the band at ``distance`` (m) for ``modem``."""
    noise = noise_psd_db(modem.carrier_khz, modem.shipping, modem.wind_speed) \
        + 10.0 * math.log10(modem.bandwidth_khz * 1000.0)
    return modem.source_level_db - path_loss_db(distance, modem.carrier_khz, modem.spreading) - noise


def ebn0_db(distance, modem: ModemParams):
    """Energy per bit over noise density (dB) at ``distance``: ``SNR + 10 log10(B / R)``."""
    return snr_db(distance, modem) + 10.0 * math.log10(modem.bandwidth_khz * 1000.0 / modem.bit_rate)


def bit_error_rate(ebn0, modulation: str = "fsk", fading: str = "awgn"):
    """Binary bit-error probability at ``ebn0`` (dB) for ``modulation`` and ``fading``."""
    g = 10.0 ** (np.asarray(ebn0, float) / 10.0)
    if modulation == "fsk":
        if fading == "awgn":
            return 0.5 * np.exp(-0.5 * g)
        if fading == "rayleigh":
            return 1.0 / (2.0 + g)
    elif modulation == "psk":
        if fading == "awgn":
            from scipy.special import erfc  # here: importing scipy.special takes ~0.4 s

            return 0.5 * erfc(np.sqrt(g))
        if fading == "rayleigh":
            return 0.5 * (1.0 - np.sqrt(g / (1.0 + g)))
    else:
        raise ValueError(f"modulation={modulation!r}: expected one of {MODULATIONS}")
    raise ValueError(f"fading={fading!r}: expected one of {FADING}")


def packet_error_rate(ber, bits, floor: float = 0.0):
    """``1 - (1 - floor) (1 - ber)^bits``: uncoded independent bit errors plus a loss floor."""
    ber = np.asarray(ber, float)
    survive = np.exp(np.asarray(bits, float) * np.log1p(-np.minimum(ber, 1.0 - 1e-16)))
    return 1.0 - (1.0 - floor) * survive


def modem_packet_error_rate(distance, modem: ModemParams):
    """Packet-loss probability of one ``modem`` packet over ``distance`` (m), any array shape.

    The chain of the module docstring: path loss -> SNR -> Eb/N0 -> BER -> PER (+ floor).
    """
    ber = bit_error_rate(ebn0_db(distance, modem) + modem.margin_db, modem.modulation, modem.fading)
    return packet_error_rate(ber, modem.payload_bits, modem.per_floor)


def logistic_packet_error_rate(distance, range_50: float, width: float, floor: float = 0.0):
    """A calibrated logistic in range: ``floor + (1 - floor) / (1 + exp(-(d - range_50) / width))``.

    ``range_50`` (m) is where the logistic part loses half the packets, ``width`` (m) > 0 sets how
    sharp the edge is (10 % to 90 % loss over 4.39 widths). ``calibrate_logistic`` fits both to
    the physical model.
    """
    if not width > 0:
        raise ValueError(f"width={width!r}: expected a positive length in m")
    z = (np.asarray(distance, float) - range_50) / width
    return floor + (1.0 - floor) * 0.5 * (1.0 + np.tanh(0.5 * z))


def calibrate_logistic(distance, per, lo: float = 0.02, hi: float = 0.98) -> tuple[float, float]:
    """``(range_50, width)`` of the logistic closest to the curve ``per(distance)``.

    A straight line through ``logit(per)`` against distance, over the points with
    ``lo < per < hi`` (the transition), gives the start; a least-squares refinement on the
    probabilities themselves over every point gives the result (on the FSK preset the worst
    absolute gap drops from 0.085 to 0.045, ``tests/test_acoustics.py``).
    """
    from scipy.optimize import least_squares

    d = np.asarray(distance, float).ravel()
    p = np.asarray(per, float).ravel()
    keep = (p > lo) & (p < hi)
    if keep.sum() < 2:
        raise ValueError(f"calibrate_logistic: {int(keep.sum())} points with {lo} < per < {hi}: "
                         "expected at least 2 (sample the transition more densely)")
    slope, intercept = np.polyfit(d[keep], np.log(p[keep] / (1.0 - p[keep])), 1)
    if not slope > 0:
        raise ValueError(f"calibrate_logistic: loss does not grow with range (slope {slope!r})")
    start = np.array([-intercept / slope, 1.0 / slope])
    scale = np.abs(start)
    fit = least_squares(lambda x: logistic_packet_error_rate(d, x[0] * scale[0], x[1] * scale[1]) - p,
                        np.sign(start), bounds=([-np.inf, 1e-6], [np.inf, np.inf]))
    return float(fit.x[0] * scale[0]), float(fit.x[1] * scale[1])


def packet_lost(uniforms, per):
    """Loss decisions: ``uniforms < per`` (both broadcast to the same shape, e.g. (B, N, N))."""
    return np.asarray(uniforms) < np.asarray(per)


def _summary() -> str:
    lines = []
    d = np.linspace(1.0, 20000.0, 20000)
    for name, m in MODEM_PRESETS.items():
        per = modem_packet_error_rate(d, m)
        r50, w = calibrate_logistic(d, per)
        lines.append(f"{name}: packet {m.duration:.3f} s, SNR at 100 m {float(snr_db(100.0, m)):.1f} dB, "
                     f"PER at 100 m {float(modem_packet_error_rate(100.0, m)):.2e}, "
                     f"logistic fit range_50 {r50:.0f} m width {w:.0f} m")
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    print(_summary())
