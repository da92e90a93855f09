"""The benchmark's robots, reaches and control laws, loaded once per pinfivebar backend.

Two scenarios, each 2000 steps of 1 ms starting at rest on the path:

- the tutorial parallelogram (the embedded robot), the tutorial reach, PD with K = 0.02,
  k = 100; feedforward with the same PD; computed torque with Kp = 400 1/s^2,
  Kd = 40 1/s;
- a general five-bar mounted vertically (gravity in the plane), PD Kp = 50, Kd = 1; the
  same feedforward and computed-torque laws on it.

:class:`Backends` loads each robot on every backend asked for and skips (with its reason)
one that this installation cannot run.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import pinfivebar as pf
from pinfivebar.tutorial.analytic import TutorialModel

#: The backends the pinfivebar rows are run on, in table order ("python" is always run).
BACKENDS = ("compiled", "python")
#: The tutorial reach: start [m], goal [m], duration [s].
TUTORIAL_REACH = ([0.273, 0.273], [0.073, 0.173], 2.0)
#: The control laws every scenario runs, in table order.
LAWS = ("pd", "feedforward", "computed-torque")


@dataclass
class Backends:
    """Which backends to benchmark, and why any of them is skipped.

    Attributes:
        wanted: Backend names asked for (``--backends``).
        skipped: Name -> reason, for every backend whose rows are skipped.
    """

    wanted: tuple[str, ...]
    skipped: dict[str, str] = field(default_factory=dict)

    def skip(self, name: str, reason: str) -> None:
        """Skip ``name``'s rows from now on, saying why on stderr (once)."""
        if name not in self.skipped:
            self.skipped[name] = reason
            print(f"benchmark: skipping the {name!r} backend rows: {reason}", file=sys.stderr)

    def load(self, path: Path | None, check: Callable[[pf.Robot], object]
             ) -> dict[str, pf.Robot]:
        """The robot at ``path`` (None: the embedded one) for every usable backend.

        ``check(robot)`` is called once on each loaded robot (a short simulation): an
        engine that loads but cannot run is skipped too.

        Raises:
            RuntimeError: If the Python backend fails, which the benchmark cannot skip.
        """
        robots = {}
        for name in self.wanted:
            if name in self.skipped:
                continue
            if name not in pf.available_backends():
                self.skip(name, "not in pinfivebar.available_backends() = "
                          f"{pf.available_backends()} (the extension was not built)")
                continue
            try:
                robot = pf.load_robot(path, backend=name)
                check(robot)
            except pf.BackendError as exc:
                self.skip(name, f"load_robot(..., backend={name!r}) raised BackendError: {exc}")
                continue
            except Exception as exc:  # noqa: BLE001 - e.g. an extension older than the package
                if name == "python":
                    raise RuntimeError(f"the Python backend failed: {exc!r}") from exc
                self.skip(name, f"the {name} backend failed with {type(exc).__name__} (not "
                          f"a BackendError; is the extension out of date? rebuild it with "
                          f"`pip install -e .`): {exc}")
                continue
            robots[name] = robot
        if "python" not in robots:
            raise RuntimeError("the benchmark needs the Python backend (--backends must "
                               "include python)")
        return robots

    def summary(self) -> str:
        """One line for the results' Machine section."""
        run = [n for n in self.wanted if n not in self.skipped]
        text = (f"available: {', '.join(pf.available_backends())}; benchmarked: "
                f"{', '.join(run)}")
        for name, reason in self.skipped.items():
            text += f"; **{name} skipped**: {reason}"
        return text


@dataclass
class Scenario:
    """One robot, one reach, its control laws, and the PD reference for the baselines.

    ``robots`` holds the robot once per benchmarked backend; the Python one (always
    there, the package's reference implementation) sets up the baselines and the
    reference solutions. ``controllers`` makes a new controller of each law in
    :data:`LAWS`, as a user writes it.
    """

    name: str
    short: str
    geometry: pf.FiveBarGeometry
    urdf: Path
    robots: dict[str, pf.Robot]
    controllers: dict[str, Callable[[], pf.Controller]]
    kp: float
    kd: float
    duration: float
    dt: float = 1e-3
    analytic: TutorialModel | None = None
    times: np.ndarray = field(init=False)
    q_des: np.ndarray = field(init=False)
    v_des: np.ndarray = field(init=False)
    q0_tree: np.ndarray = field(init=False)
    v0_tree: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        n = int(round(self.duration / self.dt))
        self.times = self.dt * np.arange(n + 1)
        self.q_des, self.v_des = self.joint_reference(self.times)
        self.q0_tree = self.robot.full_configuration(self.q_des[0])
        self.v0_tree = self.robot.null_space(self.q_des[0]) @ self.v_des[0]

    def make_controller(self) -> pf.Controller:
        """A new PD controller (the law every engine runs)."""
        return self.controllers["pd"]()

    def joint_reference(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The PD's joint reference (q_d [rad], v_d [rad/s]) on ``times``, via ``bind``."""
        controller = self.make_controller()
        controller.bind(self.robot, times)
        return controller.samples.q, controller.samples.v

    @property
    def robot(self) -> pf.Robot:
        """The robot on the Python backend (the reference; sets up the baselines)."""
        return self.robots["python"]

    @property
    def default_backend(self) -> str:
        """What ``backend="auto"`` picks when it can: compiled if benchmarked, else python."""
        return "compiled" if "compiled" in self.robots else "python"

    @property
    def limit(self) -> float:
        """Motor torque limit [N m]."""
        return self.geometry.motor_effort_limit


def _runs(make_controller: Callable[[], pf.Controller]) -> Callable[[pf.Robot], object]:
    """A check that a freshly loaded robot simulates (the first 10 ms of the reach)."""
    return lambda robot: pf.simulate(robot, make_controller(), duration=0.01)


def tutorial_scenario(backends: Backends) -> Scenario:
    """The tutorial reach on the embedded robot: PD K = 0.02, k = 100; FF; CT 400, 40."""
    reach = pf.minimum_jerk(*TUTORIAL_REACH)
    controllers = {
        "pd": lambda: pf.PDController.from_tutorial_gains(reach, 0.02, 100),
        "feedforward": lambda: pf.FeedforwardPDController(reach, 0.02, 2.0),
        "computed-torque": lambda: pf.ComputedTorqueController(reach, 400.0, 40.0),
    }
    return Scenario(
        "tutorial parallelogram (gravity normal to the plane)", "tutorial",
        pf.FiveBarGeometry.tutorial(), pf.default_robot_path(),
        backends.load(None, _runs(controllers["pd"])), controllers, 0.02, 2.0, 2.0,
        analytic=TutorialModel())


def vertical_scenario(workdir: Path, backends: Backends) -> Scenario:
    """A general five-bar (motors 0.118 m apart) mounted vertically: PD 50, 1; FF; CT."""
    geometry = pf.FiveBarGeometry.vertical()
    urdf = geometry.write_urdf(workdir / "vertical_fivebar.urdf")
    start, goal = np.array([-0.05, 0.30]), np.array([0.08, 0.20])
    reach = pf.minimum_jerk(start, goal, 2.0)
    controllers = {
        "pd": lambda: pf.PDController(reach, 50.0, 1.0),
        "feedforward": lambda: pf.FeedforwardPDController(reach, 50.0, 1.0),
        "computed-torque": lambda: pf.ComputedTorqueController(reach, 400.0, 40.0),
    }
    robots = backends.load(urdf, _runs(controllers["pd"]))
    for x in (start, goal):  # inside the workspace of the robot's modes, or this raises
        robots["python"].inverse_kinematics(x)
    return Scenario(
        "general five-bar, vertical (gravity in the plane)", "vertical", geometry, urdf,
        robots, controllers, 50.0, 1.0, 2.0)
