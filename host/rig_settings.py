"""The rig settings file: one place for what a rig is (JSON, versioned).

```
{"format": "softarm-rig-settings", "version": 1,
 "actuator": "silicone",          # silicone | mckibben: the thesis' two modules
 "channels": 3,                   # valve channels the module uses
 "limits": [82, 82, 82],          # highest digit per channel (thesis: 82 silicone, 117 McKibben)
 "dwell_s": 5.0,                  # settling time per static sample (thesis: 5 s silicone, 2 s McKibben)
 "pressure": {"bar_per_digit": 0.00586, "bar_offset": -8.224e-05, "source": "thesis eq. 4.1"},
 "registration": null}            # or the tracker -> base transform of `host register`
```

Every command that needs the rig's limits, channel count, pressure line or registration reads
this file through ``--settings PATH``; without it the built-in defaults for the silicone module
apply. `host calibrate` and `host register` write it. Unknown keys, wrong types and bad values
are refused with the file and the key named.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

from host.calibration import THESIS_LINE, PressureLine
from host.firmware_constants import MAX_CHANNELS, MCKIBBEN_MAX_DIGIT, SILICONE_MAX_DIGIT

FORMAT = "softarm-rig-settings"
VERSION = 1
MAX_DIGIT = 255

# The thesis' two modules: highest digit (15 % below the limit pressure, section 4.2.2; 117 after
# the McKibben ruptures) and the time each takes to reach a steady tip (section 4.2.2).
ACTUATORS = {"silicone": {"limit": SILICONE_MAX_DIGIT, "dwell_s": 5.0},
             "mckibben": {"limit": MCKIBBEN_MAX_DIGIT, "dwell_s": 2.0}}


class SettingsError(ValueError):
    """A rig settings file that cannot be used; the message names the file and the key."""


@dataclass(frozen=True)
class RigSettings:
    actuator: str = "silicone"
    channels: int = 3
    limits: tuple = (SILICONE_MAX_DIGIT,) * 3
    dwell_s: float = 5.0
    pressure: PressureLine = THESIS_LINE
    registration: dict | None = None  # host.registration.Registration.to_dict()
    source: str | None = field(default=None, compare=False)

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": VERSION, "actuator": self.actuator,
                "channels": self.channels, "limits": list(self.limits), "dwell_s": self.dwell_s,
                "pressure": self.pressure.to_dict(), "registration": self.registration}

    def with_changes(self, **changes) -> "RigSettings":
        return replace(self, **changes)


def default_settings(actuator="silicone", channels=3) -> RigSettings:
    """The built-in settings for one of the thesis' modules."""
    if actuator not in ACTUATORS:
        raise SettingsError(f"unknown actuator {actuator!r}; choose one of {', '.join(ACTUATORS)}")
    spec = ACTUATORS[actuator]
    return RigSettings(actuator=actuator, channels=int(channels),
                       limits=(spec["limit"],) * int(channels), dwell_s=spec["dwell_s"])


def _check(settings: RigSettings, where: str) -> RigSettings:
    if settings.actuator not in ACTUATORS:
        raise SettingsError(f"{where}: actuator {settings.actuator!r} is not one of {', '.join(ACTUATORS)}")
    if isinstance(settings.channels, bool) or not isinstance(settings.channels, int) \
            or not 1 <= settings.channels <= MAX_CHANNELS:
        raise SettingsError(f"{where}: channels must be an integer 1..{MAX_CHANNELS}, got {settings.channels!r}")
    limits = settings.limits
    if len(limits) != settings.channels:
        raise SettingsError(f"{where}: limits has {len(limits)} values for {settings.channels} channels")
    for limit in limits:
        if isinstance(limit, bool) or not isinstance(limit, int) or not 1 <= limit <= MAX_DIGIT:
            raise SettingsError(f"{where}: limits must be integer digits 1..{MAX_DIGIT}, got {limit!r}")
    if isinstance(settings.dwell_s, bool) or not isinstance(settings.dwell_s, (int, float)) \
            or not 0 < settings.dwell_s < 3600:
        raise SettingsError(f"{where}: dwell_s must be a number of seconds in (0, 3600), got {settings.dwell_s!r}")
    line = settings.pressure
    if not (line.bar_per_digit > 0 and abs(line.bar_offset) < 10):
        raise SettingsError(f"{where}: pressure line {line.bar_per_digit} bar/digit, offset "
                            f"{line.bar_offset} bar is not a valve curve")
    return settings


def parse_settings(data, source="<settings>") -> RigSettings:
    """RigSettings from a decoded JSON object, strictly checked."""
    if not isinstance(data, dict):
        raise SettingsError(f"{source}: not a JSON object")
    if data.get("format") != FORMAT:
        raise SettingsError(f"{source}: not a rig settings file (format {data.get('format')!r}, "
                            f"expected {FORMAT!r})")
    if data.get("version") != VERSION:
        raise SettingsError(f"{source}: settings version {data.get('version')!r}; this host reads version {VERSION}")
    known = {"format", "version", "actuator", "channels", "limits", "dwell_s", "pressure", "registration"}
    unknown = sorted(set(data) - known)
    if unknown:
        raise SettingsError(f"{source}: unknown key(s) {', '.join(unknown)}")
    missing = sorted(known - set(data))
    if missing:
        raise SettingsError(f"{source}: missing key(s) {', '.join(missing)}")
    pressure = data["pressure"]
    try:
        line = PressureLine.from_dict(pressure)
    except (TypeError, KeyError, ValueError, AttributeError):
        raise SettingsError(f"{source}: pressure must hold bar_per_digit and bar_offset numbers, "
                            f"got {pressure!r}") from None
    limits = data["limits"]
    if not isinstance(limits, list):
        raise SettingsError(f"{source}: limits must be a list of digits, got {limits!r}")
    registration = data["registration"]
    if registration is not None:
        from host.registration import Registration
        try:
            Registration.from_dict(registration)
        except (TypeError, KeyError, ValueError, AttributeError) as error:
            raise SettingsError(f"{source}: registration: {error}") from None
    settings = RigSettings(actuator=data["actuator"], channels=data["channels"], limits=tuple(limits),
                           dwell_s=data["dwell_s"], pressure=line, registration=registration,
                           source=source)
    return _check(settings, source)


def load_settings(path) -> RigSettings:
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SettingsError(f"{path}: settings file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SettingsError(f"{path}: cannot read settings file ({error})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise SettingsError(f"{path}, line {error.lineno}: not valid JSON ({error.msg})") from None
    return parse_settings(data, str(path))


def save_settings(settings: RigSettings, path) -> None:
    _check(settings, str(path))
    Path(path).write_text(json.dumps(settings.to_dict(), indent=2) + "\n", encoding="utf-8")


def settings_or_default(path=None, actuator=None) -> RigSettings:
    """The settings in ``path``, or the built-in ones (for ``actuator``, default silicone)."""
    if path is not None:
        settings = load_settings(path)
        if actuator is not None and actuator != settings.actuator:
            raise SettingsError(f"{path}: the settings are for a {settings.actuator} module, "
                                f"--actuator says {actuator}")
        return settings
    return default_settings(actuator or "silicone")
