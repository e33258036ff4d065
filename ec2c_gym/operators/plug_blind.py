"""PlugBlind's scripted operator: it aims at the blind estimate and corrects after a felt jam.

:class:`PlugBlindOperator` is :class:`~ec2c_gym.operators.plug.PlugOperator` reading the holes
from the task state; its corrections (:data:`CORRECTIONS`) and what each reads are in its
docstring and ``docs/operators.md``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np

from ec2c_gym.operators.plug import PlugOperator
from ec2c_gym.tasks.observed import pose
from ec2c_gym.tasks.view import TaskView

#: :class:`PlugBlindOperator`'s corrections after a felt jam.
CORRECTIONS = ("reaim", "feel", "side_view", "spiral")
#: How far (m) the side-view correction lifts the hand after a jam before it realigns: about the
#: height its first insertion starts from. Starting at 4 mm, the sideways drift with which the
#: descent begins (about 1 mm) reached the faceplate before the alignment could take it out:
#: with the human model 2 of 14 seeds inserted, against 7 of 14 from 15 mm.
SIDE_VIEW_PULL_OUT_M = 0.015


def square_spiral(step: float, radius: float) -> np.ndarray:
    """Corners (n, 2) of a square spiral about 0 in the socket frame, legs along its x and y
    (the holes' sides), ``step`` apart, out to ``radius``: a prong over a hole drops in only
    when it is within the clearance on both axes, so the legs sweep strips ``step`` wide."""
    corners, p = [np.zeros(2)], np.zeros(2)
    dirs = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.0, -1.0]])
    leg = 0
    while np.abs(p).max() <= radius:
        p = p + dirs[leg % 4] * step * (leg // 2 + 1)
        corners.append(p)
        leg += 1
    return np.array(corners)


class PlugBlindOperator(PlugOperator):
    """PlugBlind's operator: it aims where the policy's view says and corrects once it feels a jam.

    It aims at the task state's hole estimate (``obs["task_state"][7:10]``: the wrist camera's
    calibration error and jitter and, within 2 cm of the faceplate, PlugBlind's 2-4 mm error),
    low-passed with time constant ``estimate_s`` as a person's judgement of a jittery view, and
    judges progress by the measured TCP height (E), not by seeing the prongs enter. The error is
    larger than the 0.5 mm clearance, so the first attempt lands on the faceplate. A jam (the
    command pushing below a hand that no longer descends, the mismatch, for ``jam_s``, while the
    wrench reads more than ``jam_force_n`` of downward push) triggers a correction, counted in
    ``corrections`` (recorded per episode as ``operator_stats``):

    * ``correction="reaim"`` (the default, the recording operator): re-aim from where the holes
      show, with only what a policy's observation holds. It reads the prongs, like the holes,
      from the task state's estimates (the plug's pose; a policy never sees the true prongs),
      and feels the jam in the mismatch alone: E_z stalls with the command ``jam_mismatch_m``
      (4 mm) below it. Then it lifts the hand ``reaim_clear_m`` (26 mm) above where it stopped,
      so that the prong tips are clear of the 2 cm within which the flange hides the holes,
      aligns the prongs on the estimate there (at least ``reaim_settle_s``, 0.5 s, for the
      low-passed estimate to shed the occluded view's error; at most ``reaim_align_s``, 1 s)
      and keeps that hole estimate as its aim: it descends at ``insert_speed`` steering the
      estimated prongs onto the kept aim and never reads the occluded holes again. E dropping
      1 mm below the contact height means the prongs are in: the push goes on. A second jam
      re-aims again. It is what a chunked policy can do: the 0.9 s descent is about one
      execution horizon of the paper's protocol (0.75 s), planned from a frame in which the
      holes show. Held-out seeds: ``docs/operators.md``.
    * ``correction="side_view"`` (the recording operator until the re-aim): lift the prongs clear,
      realign them on the true holes and push again, from then on watching the prongs as
      :class:`PlugOperator` does (its progress and its ``side_view_jam_s`` jam time). The
      paper's operators had "side views for contact-heavy tasks such as Blind Plug Insertion"
      (privileged context the policy does not get); the demonstrations hold the collision with
      the faceplate, the felt jam and the correction after it. Seeds 0-49: 50/50 bare, 33/50
      with the human model, 36 corrections in those 33 (``tools/operator_success.py``).
    * ``correction="spiral"``: search by feel alone. Pressing ``press_m`` below the contact
      height, it slides the plug over the faceplate along an outward spiral
      (``search_pitch_m`` per turn, at ``search_speed`` m/s, out to ``search_radius_m``) until
      the hand drops ``drop_m`` (the prongs found the holes), then pushes them home; a search
      that reaches its radius lifts, realigns on the estimate and starts again. It inserts 18
      of 30 fresh seeds (200-229) bare and 13 of 30 with the human model: pressed on the
      faceplate, friction holds the plug against the arm's low lateral stiffness (y: 313-795
      N/m, Table 2), so the plug lags the spiral. The settings came from a sweep on seeds 0-11
      (4/12 at the first ones): a light press (0.8 mm) and a fast, coarse spiral (3 cm/s,
      1.5 mm a turn, out to 6 mm) let the plug follow best, and the drop that ends a search
      must be smaller than the press (0.5 mm).
    * ``correction="feel"``: search by feel with only what a policy's observation holds (E, C,
      the mismatch, the task state's yaw), never the wrench nor the holes. The jam is the
      stall of E_z while the command runs on below it by more than ``jam_mismatch_m`` (4 mm;
      the free descent's lag is about 1 mm). The hand then presses ``feel_press_m`` (1 mm)
      below its contact height plus the servo's offset measured while hovering before the
      push, and slides, as E measures it, along a square spiral about where it stopped: legs
      along the socket's axes (a prong drops in only within the 0.5 mm clearance on both
      axes, so each leg sweeps a strip; ``feel_step_m`` = 0.7 mm apart, out to
      ``feel_radius_m`` = 8 mm), at ``feel_speed`` (2 cm/s). Friction holds the plug against
      the arm's low lateral stiffness, so the command leads the path by a lead learnt from
      how far E lags and an integral holds E on the leg's line; E dropping ``feel_drop_m``
      (0.6 mm) below the contact is a find, pushed home straight down, and a hand still on
      the faceplate ``jam_s`` later a false find (the search goes on). A spiral that ends
      lifts, realigns on the estimate and searches again, shifted half a step. Its alignment
      ends after ``feel_align_s`` (2 s): the believed prongs' jitter (observation-only) never
      meets the 0.4 mm criterion, and the error the search takes out is larger. Seeds 0-19:
      15/20 bare, 6/20 with the human model, 5/20 observation-only; held-out seeds
      from 1,000,000: 19/20, 8/20, 12/20 with v4's per-entry perception, 12/20 bare and 10/20
      observation-only on v5's per-camera model (stick-slip: the plug sticks until the lead
      beats friction, then jumps a few mm, off the strip).
    """

    # The re-aim's lift is a free motion; its alignment and descent are fine corrections.
    fine_phases: ClassVar[tuple[tuple[str, tuple[str, ...]], ...]] = (
        ("phase", ("align", "insert", "reaim_align", "reaim_descend")),
    )

    def __init__(
        self,
        estimate_s: float = 0.2,
        correction: str = "reaim",
        search_pitch_m: float = 0.0015,
        search_speed: float = 0.03,
        search_radius_m: float = 0.006,
        press_m: float = 0.0008,
        drop_m: float = 0.0005,
        jam_s: float = 0.15,
        jam_force_n: float = 2.0,
        side_view_jam_s: float = 0.75,
        feel_step_m: float = 0.0007,
        feel_radius_m: float = 0.008,
        feel_speed: float = 0.02,
        feel_tol_m: float = 0.0002,
        feel_gate_m: float = 0.0005,
        feel_gain: float = 0.1,
        feel_home_m: float = 0.002,
        feel_press_m: float = 0.001,
        feel_drop_m: float = 0.0006,
        jam_mismatch_m: float = 0.004,
        feel_align_s: float = 2.0,
        reaim_clear_m: float = 0.026,
        reaim_settle_s: float = 0.5,
        reaim_align_s: float = 1.0,
        **kwargs: Any,
    ) -> None:
        if correction in ("feel", "reaim"):
            kwargs.setdefault("align_s", feel_align_s)
        super().__init__(jam_s=jam_s, **kwargs)
        self.jam_force_n = jam_force_n
        self.side_view_jam_s = side_view_jam_s
        if correction not in CORRECTIONS:
            raise ValueError(f"correction must be one of {CORRECTIONS}, got {correction!r}")
        self.correction = correction
        self.estimate_s = estimate_s
        self.search_pitch_m = search_pitch_m
        self.search_speed = search_speed
        self.search_radius_m = search_radius_m
        self.press_m = press_m
        self.drop_m = drop_m
        self.feel_step_m = feel_step_m
        self.feel_radius_m = feel_radius_m
        self.feel_speed = feel_speed
        self.feel_tol_m = feel_tol_m
        self.feel_gate_m = feel_gate_m
        self.feel_gain = feel_gain
        self.feel_home_m = feel_home_m
        self.feel_press_m = feel_press_m
        self.feel_drop_m = feel_drop_m
        self.jam_mismatch_m = jam_mismatch_m
        self.reaim_clear_m = reaim_clear_m
        self.reaim_settle_s = reaim_settle_s
        self.reaim_align_s = reaim_align_s

    def reset(self, env: gym.Env | TaskView, obs: dict[str, Any], info: dict[str, Any]) -> None:
        super().reset(env, obs, info)
        self.estimate = np.asarray(obs["task_state"][7:10], dtype=np.float64).copy()
        self.corrections = 0
        self.search: dict[str, Any] | None = None
        self.side_view = False
        self.hover_offset: np.ndarray = np.zeros(3)
        self.searches = 0
        self.reaim: dict[str, Any] | None = None

    def hole_target(self, obs: dict[str, Any]) -> np.ndarray:
        a = self.dt / (self.estimate_s + self.dt)
        self.estimate += a * (np.asarray(obs["task_state"][7:10]) - self.estimate)
        return super().hole_target(obs) if self.side_view else self.estimate

    def progress(self, info: dict[str, Any], tips: np.ndarray) -> float:
        if self.side_view:
            return super().progress(info, tips)
        return -float(info["execution"][2])

    def full_depth(self) -> float:
        if self.side_view:
            return super().full_depth()
        return np.inf  # it cannot see the depth; a full insertion ends the episode anyway

    def pressing(self, info: dict[str, Any]) -> bool:
        # By feel: the hand presses down (a slow, delayed descent in the air is no jam). The
        # feel correction reads it off the mismatch: the command runs below a hand that stays.
        if self.side_view:
            return True
        if self.correction in ("feel", "reaim"):
            return self._sunk(info)
        return float(info["tcp_wrench"][2]) > self.jam_force_n

    def _sunk(self, info: dict[str, Any]) -> bool:
        """The command runs ``jam_mismatch_m`` below a hand that stays: pressing, by feel."""
        return float(info["execution"][2] - info["command"][2]) > self.jam_mismatch_m

    def tips(self, obs: dict[str, Any]) -> np.ndarray:
        # The re-aim reads the prongs as a policy does: from the plug's estimated pose.
        if self.correction == "reaim":
            return self.task.prong_tips_at(pose(obs["task_state"]))
        return super().tips(obs)

    def pull_out(self) -> float:
        if self.side_view:
            return SIDE_VIEW_PULL_OUT_M
        return 0.012  # it cannot see how deep the prongs are: lift clear of any

    def on_jam(self) -> None:
        self.corrections += 1
        if self.correction == "side_view" and not self.side_view:
            # From now on it watches the prongs from the side, as the privileged operator does.
            self.side_view = True
            self.jam_ticks = round(self.side_view_jam_s / self.dt)

    def __call__(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        if self.phase == "home":
            return self._home(info)
        if self.search is not None:
            return self._feel(info) if self.correction == "feel" else self._slide(info)
        if self.reaim is not None:
            return self._reaim(obs, info)
        if self.phase == "insert" and self.timer == 0:
            # Hovering still above the faceplate: the servo's offset with no contact.
            self.hover_offset = np.asarray(
                info["command"][:3] - info["execution"][:3], dtype=np.float64
            )
        jams = self.retries
        cmd = super().__call__(obs, info)
        if self.retries > jams and self.correction == "reaim":
            self._start_reaim(info)
            return self._reaim(obs, info)
        if self.retries > jams and self.correction == "feel":
            self.retries -= 1
            self.phase = "search"
            self.search = self._new_feel_search(info)
            return self._feel(info)
        if self.retries > jams and self.correction == "spiral":
            # The base operator felt a jam and pulled out to realign: search by feel instead.
            self.retries -= 1
            self.phase = "insert"
            z = float(info["execution"][2])
            self.search = {"centre": self.cmd[:2].copy(), "z": z, "angle": 0.0}
            return self._slide(info)
        return cmd

    def _start_reaim(self, info: dict[str, Any]) -> None:
        self.phase, self.timer = "reaim_lift", 0
        self.reaim = {"z": float(info["execution"][2]), "ok": 0, "stall": 0, "in": False}

    def _reaim(self, obs: dict[str, Any], info: dict[str, Any]) -> np.ndarray:
        """One tick of the re-aim (see the class docstring): lift clear of the occlusion,
        align on the estimate and keep it, descend onto the kept aim; a stall re-aims."""
        r = self.reaim
        assert r is not None
        self.timer += 1
        e_z = float(info["execution"][2])
        tips = self.tips(obs).mean(axis=0)
        hole = self.hole_target(obs)  # the estimate follows the view, occluded or not
        if self.phase == "reaim_lift":
            top = r["z"] + self.reaim_clear_m + self.hover_offset[2]
            self.cmd[2] = min(self.cmd[2] + self.speed * self.dt, top)
            if e_z > r["z"] + self.reaim_clear_m - 0.001:
                self.phase, self.timer = "reaim_align", 0
        elif self.phase == "reaim_align":
            err = hole[:2] - tips[:2]
            self.cmd[:2] += 0.08 * err
            r["ok"] = r["ok"] + 1 if np.abs(err).max() < 0.0003 else 0
            t = self.timer * self.dt
            if t > self.reaim_settle_s and (r["ok"] > 10 or t > self.reaim_align_s):
                self.phase, self.timer, r["aim"] = "reaim_lower", 0, hole[:2].copy()
        else:
            self.cmd[:2] += 0.03 * (r["aim"] - tips[:2])
            # Down to 4 mm above the faceplate as a free motion, then at the insertion's speed.
            if self.phase == "reaim_lower" and e_z < r["z"] + 0.004:
                self.phase = "reaim_descend"
            fast = self.phase == "reaim_lower"
            step = (self.speed * 0.3 if fast else self.insert_speed) * self.dt
            self.cmd[2] = max(r["z"] - 0.02 - self.push_depth, self.cmd[2] - step)
            r["in"] = r["in"] or e_z < r["z"] - 0.001
            r["stall"] = r["stall"] + 1 if not r["in"] and self._sunk(info) else 0
            if r["stall"] > self.jam_ticks:  # on the faceplate again: re-aim from here
                self.corrections += 1
                self.retries += 1
                self._start_reaim(info)
        return self.cmd.copy()

    def _slide(self, info: dict[str, Any]) -> np.ndarray:
        s = self.search
        assert s is not None
        if float(info["execution"][2]) < s["z"] - self.drop_m:  # the prongs dropped in
            self.search = None
            self.best_depth, self.stalled = -np.inf, 0
            return self.cmd.copy()
        radius = self.search_pitch_m * (0.5 + s["angle"] / (2 * np.pi))
        if radius > self.search_radius_m:  # not found: lift, realign, try again
            self.search = None
            self.cmd[2] = s["z"] + self.pull_out()
            self.phase, self.timer = "back_off", 0
            self.retries += 1
            return self.cmd.copy()
        s["angle"] += self.search_speed * self.dt / radius
        self.cmd[:2] = s["centre"] + radius * np.array([np.cos(s["angle"]), np.sin(s["angle"])])
        self.cmd[2] = s["z"] - self.press_m
        return self.cmd.copy()

    def _new_feel_search(self, info: dict[str, Any]) -> dict[str, Any]:
        """A square spiral of E targets about where the hand stopped, along the socket's axes
        (each later search shifted by half a step, to sweep between the earlier strips)."""
        e = np.asarray(info["execution"][:3], dtype=np.float64)
        yaw = self.task.socket_yaw(self.view.record)
        c, s = np.cos(yaw), np.sin(yaw)
        shift = 0.5 * self.feel_step_m * (self.searches % 2)
        local = square_spiral(self.feel_step_m, self.feel_radius_m) + shift
        self.searches += 1
        corners = e[:2] + local @ np.array([[c, s], [-s, c]])
        return {"corners": corners, "leg": 1, "z": e[2], "ref": 0.0, "lead": 0.0, "cross": 0.0}

    def _feel(self, info: dict[str, Any]) -> np.ndarray:
        """One tick of the search by feel: press lightly (the contact height plus the hover
        offset, less ``feel_press_m``) and slide the hand, as E measures it, along the spiral's
        legs at ``feel_speed``; friction holds the plug against the arm's low lateral stiffness,
        so the command leads the path by a lead learnt from how far E lags, and an integral
        holds E on the leg's line. The prongs found the holes when E drops ``feel_drop_m``."""
        s = self.search
        assert s is not None
        e = np.asarray(info["execution"][:3], dtype=np.float64)
        if e[2] < s["z"] - self.feel_drop_m:
            self.phase, self.timer = "home", 0
            self.home_xy = e[:2].copy()
            return self._home(info)
        a, b = s["corners"][s["leg"] - 1], s["corners"][s["leg"]]
        length = float(np.linalg.norm(b - a))
        u = (b - a) / length
        n = np.array([-u[1], u[0]])
        along, cross = float((e[:2] - a) @ u), float((e[:2] - a) @ n)
        if along >= length - self.feel_tol_m:
            return self._next_leg(s)
        s["ref"] = min(length, s["ref"] + self.feel_speed * self.dt, along + self.feel_gate_m)
        lag = s["ref"] - along
        s["lead"] = float(np.clip(s["lead"] + self.feel_gain * (lag - self.feel_tol_m), 0, 0.006))
        s["cross"] -= self.feel_gain * cross
        self.cmd[:2] = a + u * (s["ref"] + s["lead"]) + n * s["cross"] + self.hover_offset[:2]
        self.cmd[2] = s["z"] + self.hover_offset[2] - self.feel_press_m
        return self.cmd.copy()

    def _next_leg(self, s: dict[str, Any]) -> np.ndarray:
        """Turn at a corner (the lead that beat friction carries over), or, at the spiral's
        end, lift, realign on the estimate and search again."""
        s["leg"], s["ref"], s["cross"] = s["leg"] + 1, 0.0, 0.0
        if s["leg"] == len(s["corners"]):
            self.search = None
            self.cmd[2] = s["z"] + self.pull_out()
            self.phase, self.timer = "back_off", 0
            self.retries += 1
        return self.cmd.copy()

    def _home(self, info: dict[str, Any]) -> np.ndarray:
        """Push the found prongs home: straight down, the hand held where it dropped in. A
        hand still on the faceplate after ``jam_s`` was a false find: the search goes on."""
        self.timer += 1
        s = self.search
        if s is not None and self.timer > self.jam_ticks:
            if float(info["execution"][2]) > s["z"] - self.feel_home_m:
                self.phase = "search"
                return self._feel(info)
            self.search = None  # in the holes: the push goes on
        self.cmd[:2] = self.home_xy + self.hover_offset[:2]
        self.cmd[2] -= self.insert_speed * self.dt
        self.cmd[2] = max(self.cmd[2], float(info["execution"][2]) - 0.02 - self.push_depth)
        return self.cmd.copy()

    def settings(self) -> dict[str, Any]:
        return {"correction": self.correction}

    def episode_stats(self) -> dict[str, int]:
        return {**super().episode_stats(), "corrections": self.corrections}
