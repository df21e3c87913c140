"""A run as the data set `host train` reads: digits in, steady tip out, the plan's tags and the
per-sample tracker figures as extra columns, the run's metadata as ``#`` comment lines, the
frame the positions are in.

With a registration in the run (``--settings`` holding one when the run started) the positions
are moved from the tracker frame into the robot base frame and the data set says so; without
one they stay in the tracker frame, which is recorded. Flagged samples are left out unless
kept (then with a ``flagged`` column); samples without any valid reading are always left out:
they have no position.
"""
from __future__ import annotations

import csv
import json
from dataclasses import dataclass

import numpy as np

from host.acquisition.store import RunError, RunStore, Sample


@dataclass
class RunExport:
    dataset: object               # host.data.Dataset
    flagged: list[Sample]         # every flagged sample of the run (kept or not)
    missing: list[int]            # plan steps not taken (an unfinished run)
    without_position: list[int]   # flagged samples left out even when kept: no valid reading
    frame: str


def _steps_text(steps) -> str:
    steps = list(steps)
    shown = ", ".join(map(str, steps[:10]))
    return shown + (f", ... ({len(steps)} in all)" if len(steps) > 10 else "")


def metadata_comments(meta: dict, sessions: list[dict]) -> list[str]:
    """The run's metadata as data set comment lines (without the frame and units lines)."""
    plan = meta["plan"]
    board = meta["board"]
    lines = [
        f"acquisition run {meta['run_name']} ({meta['format']} {meta['version']}), created "
        f"{meta['created_utc']} by softarm-host {meta.get('host_version', '?')}",
        f"plan: {plan['kind']} {json.dumps(plan['parameters'])}; seed {plan['seed']}; "
        f"{plan['steps']} steps; file {plan['path']} sha256 {plan['sha256']}",
        f"robot: {meta['robot']}; actuator {plan['actuator']}; plan limits "
        f"{' '.join(map(str, plan['limits']))}; board limits {' '.join(map(str, board['max_digit']))}",
        f"board: {board['board_id']}, firmware {board['firmware_version']}, protocol "
        f"{board['protocol_version']}, {board['channel_count']} channels; time scale "
        f"{meta['time_scale']:g}",
        f"tracker: {meta['tracker']['spec']} (frame {meta['tracker']['frame']})",
        f"sampling: {meta['sampling_text']}",
    ]
    if meta.get("simulated_rig"):
        sim = meta["simulated_rig"]
        lines.append(f"simulated rig: robot {sim['robot']}, tracker noise {sim['noise_mm']:g} mm, "
                     f"dropout {sim['dropout']:g}, seed {sim['seed']}")
    resumed = sessions[1:]
    text = f"sessions: {len(sessions)}"
    if resumed:
        text += "; resumed " + "; ".join(
            f"session {s['session']} at {s['started_utc']}" + (f" ({s['details']['plant']})"
                                                               if s['details'].get('plant') else "")
            for s in resumed)
    lines.append(text)
    for session in sessions:
        if session["details"].get("link_timeout_ms") != session["details"].get("link_timeout_found_ms"):
            lines.append(f"session {session['session']}: board link timeout leased at "
                         f"{session['details'].get('link_timeout_ms')} board ms for the time scale "
                         f"(configured {session['details'].get('link_timeout_found_ms')})")
    return lines


def export_run(store: RunStore, keep_flagged: bool = False, tracker_frame: bool = False) -> RunExport:
    """The run's data set (see the module doc)."""
    from host.data import Dataset, input_names, output_names
    from host.registration import Registration, frame_comment, with_frame

    meta = store.meta
    if meta["tracker"]["kind"] == "external":
        raise RunError(f"{store.path}: the run used an external tracker; its positions come from "
                       f"the capture: host import-c3d CAPTURE.c3d --log "
                       f"{store.path.with_name(store.path.stem)}.commands-<session>.csv --out DATA.csv")
    samples = store.samples()
    n_channels = meta["plan"]["channels"]
    flagged = [s for s in samples if s.flagged]
    has_position = [bool(np.all(np.isfinite(s.position_mm))) for s in samples]
    rows = [s for s, ok in zip(samples, has_position) if ok and (keep_flagged or not s.flagged)]
    without_position = [s.step for s, ok in zip(samples, has_position) if not ok]
    done = {s.step for s in samples}
    missing = [step for step in range(meta["plan"]["steps"]) if step not in done]

    positions = np.array([s.position_mm for s in rows]).reshape(-1, 3)
    registration = meta.get("registration")
    comments = metadata_comments(meta, store.sessions())
    if registration is not None and not tracker_frame:
        reg = Registration.from_dict(registration)
        positions = reg.apply(positions) if len(positions) else positions
        note = (f"registered from {reg.from_frame}, RMS {reg.rms_mm:.3g} mm over {reg.points} "
                f"points, {reg.fitted_utc}")
        comments = with_frame(comments, reg.to_frame, note)
        frame = reg.to_frame
    else:
        frame = meta["tracker"]["frame"]
        comments = [frame_comment(frame) + (" (the tracker frame; the run has a registration to "
                                            f"{registration['to_frame']})" if registration else
                                            " (the tracker frame)")] + comments
    kept = "kept (column flagged)" if keep_flagged else "left out"
    comments.append(f"flagged: {len(flagged)} of {len(samples)} samples {kept}"
                    + (f"; {len(without_position)} without a valid reading always left out"
                       if without_position else ""))
    if missing:
        comments.append(f"unfinished: {len(missing)} of {meta['plan']['steps']} plan steps not "
                        f"taken (steps {_steps_text(missing)})")

    def column(name, dtype=float):
        values = np.array([getattr(s, name) for s in rows], dtype=dtype)
        if dtype is float and np.isnan(values).any():
            # host.data.save_dataset cannot write NaN in a numeric column (it rounds every value
            # to test for a whole number); as text "nan" it reads back as the same float column
            return np.array(["nan" if np.isnan(v) else repr(float(v)) for v in values])
        return values

    extra = {"step": column("step", np.int64), "pattern": np.array([s.pattern for s in rows], dtype=str),
             "level": column("level", np.int64), "visit": column("visit", np.int64),
             "session": column("session", np.int64), "readings": column("readings", np.int64),
             "valid_readings": column("valid_readings", np.int64),
             "spread_mm": column("spread_mm"), "quality": column("quality"),
             "speed_mm_s": column("speed_mm_s"), "duration_s": column("duration_s")}
    if keep_flagged:
        extra["flagged"] = np.array([int(s.flagged) for s in rows], dtype=np.int64)
    names = input_names(n_channels)
    inputs = np.array([s.applied for s in rows], dtype=float).reshape(-1, n_channels)
    order = ["step"] + names + output_names(1) + [k for k in extra if k != "step"]
    dataset = Dataset(inputs=inputs, outputs=positions, input_names=names,
                      output_names=output_names(1), extra=extra, integer_inputs=True,
                      source=str(store.path), comments=comments, column_order=order,
                      input_unit="digits")
    return RunExport(dataset=dataset, flagged=flagged, missing=missing,
                     without_position=without_position, frame=frame)


def write_flagged(export: RunExport, path, n_channels: int) -> None:
    """Every flagged sample of the run: step, digits, tags, counts and the reasons."""
    with open(path, "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle, lineterminator="\n")
        writer.writerow(["step", *[f"u{i}" for i in range(n_channels)], "pattern", "session",
                         "readings", "valid_readings", "spread_mm", "speed_mm_s", "reason"])
        for s in export.flagged:
            writer.writerow([s.step, *s.applied, s.pattern, s.session, s.readings, s.valid_readings,
                             "" if np.isnan(s.spread_mm) else f"{s.spread_mm:.4g}",
                             "" if np.isnan(s.speed_mm_s) else f"{s.speed_mm_s:.4g}",
                             "; ".join(s.reasons)])
