"""
Scenarios: the planner's, the simulator's and the controller's parameters of one run.

A scenario is a YAML file (``config/scenarios``, installed to ``share/vsfuzzy_scenarios``) with a
``planner``, a ``sim`` and a ``controller`` block; :class:`Scenario` loads it, applies the
command line's overrides and merges a controller ``--params-file`` over it, validates every block
against the nodes' parameter specs and plans its path.  Pure: no ROS graph, no process.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
import json
import math
from pathlib import Path
from typing import Any

from path_planner.settings import plan_from_parameters
from path_planner.trajectory import Reference
from scara_model import load_model, ScaraModel
from scara_sim.settings import build_plant

__all__ = ['Scenario', 'ScenarioError', 'list_scenarios', 'scenario_dir', 'tuned_params_file']


class ScenarioError(ValueError):
    """A scenario file that is missing, malformed or names unknown parameters."""


def scenario_dir() -> Path:
    """Installed scenarios (share/vsfuzzy_scenarios/config/scenarios)."""
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory('vsfuzzy_scenarios')) / 'config' / 'scenarios'


def list_scenarios() -> list[str]:
    return sorted(p.stem for p in scenario_dir().glob('*.yaml'))


@dataclass
class Scenario:
    name: str
    description: str = ''
    planner: dict[str, Any] = field(default_factory=dict)
    sim: dict[str, Any] = field(default_factory=dict)
    controller: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def load(cls, name_or_path: str | Path) -> 'Scenario':
        path = Path(name_or_path)
        if not path.suffix:
            path = scenario_dir() / f'{name_or_path}.yaml'
        if not path.exists():
            raise ScenarioError(
                f"scenario '{name_or_path}' not found (known: {', '.join(list_scenarios())})"
            )
        from vsfuzzy_params import ParameterError, read_yaml_file

        try:
            data = read_yaml_file(path, 'scenario')
        except ParameterError as exc:
            raise ScenarioError(str(exc)) from None
        if not isinstance(data, dict):
            raise ScenarioError(f'{path}: expected a mapping')
        unknown = set(data) - {'name', 'description', 'planner', 'sim', 'controller'}
        if unknown:
            raise ScenarioError(f'{path}: unknown key(s) {", ".join(sorted(unknown))}')
        return cls(
            name=str(data.get('name', path.stem)),
            description=str(data.get('description', '')),
            planner=dict(data.get('planner') or {}),
            sim=dict(data.get('sim') or {}),
            controller=dict(data.get('controller') or {}),
        )

    def with_overrides(
        self,
        *,
        controller: str | None = None,
        payload: str | float | None = None,
        speed_mm_s: float | None = None,
        quantise: bool | None = None,
        name: str | None = None,
    ) -> 'Scenario':
        s = copy.deepcopy(self)
        tags = []
        if controller is not None:
            s.controller['controller'] = controller
        if payload is not None:
            named = load_model().payloads  # the model's named payloads ('none', 'paper')
            if isinstance(payload, str) and payload in named:
                mass, inertia = named[payload].mass, named[payload].inertia
            else:
                try:
                    mass, inertia = float(payload), 0.0
                except ValueError:
                    mass = math.nan
                if not (math.isfinite(mass) and 0.0 <= mass <= 50.0):
                    raise ScenarioError(
                        "--payload must be 'none', 'paper' or a mass in [0, 50] kg, got "
                        f'{payload!r}'
                    )
            s.sim['payload_mass'], s.sim['payload_inertia'] = mass, inertia
            tags.append(f'payload{mass:g}')
        if speed_mm_s is not None:
            if not (math.isfinite(speed_mm_s) and 0 < speed_mm_s <= 10000):
                raise ScenarioError(f'--speed must be in (0, 10000] mm/s, got {speed_mm_s}')
            s.planner['v_max'] = speed_mm_s / 1000.0
            tags.append(f'{speed_mm_s:g}mms')
        if quantise is not None:
            s.sim['quantise'] = quantise
            # The controller knows the sensor: exact positions need no middle-of-the-count shift.
            s.controller['resolver.unbiased'] = quantise
            if not quantise:
                tags.append('noquant')
        s.name = name or '_'.join([self.name, *tags])
        return s

    def with_controller_params(self, path: str | Path) -> 'Scenario':
        """
        Return the scenario with a controller params file merged over its controller block.

        The file is in ``--params-file`` format; a ScenarioError names the file and the key when it
        is unusable.
        """
        from vsfuzzy_controller.settings import SPECS, unused_by_law
        from vsfuzzy_params import load_parameter_file, ParameterError, validate

        try:
            values = load_parameter_file(path, 'controller')
            validate(SPECS, values, require_all=False)
        except ParameterError as exc:
            raise ScenarioError(f'{path}: {exc}') from None
        if not values:
            raise ScenarioError(f'{path}: no controller parameters (a /** or /controller section)')
        s = copy.deepcopy(self)
        s.controller.update(values)
        unused = unused_by_law(s.controller_name, values)
        if unused:
            raise ScenarioError(
                f'{path}: {", ".join(unused)} not used by the {s.controller_name} law (set '
                "'controller' in the file, or drop them)"
            )
        return s

    @property
    def controller_name(self) -> str:
        return self.controller.get('controller', 'vsfuzzy')

    def plan(self, model: ScaraModel) -> Reference:
        return plan_from_parameters(self.planner, model)

    def description_json(self, *, plant: str) -> str:
        """
        Return the scenario as run, for the bag (the recorder's run_description), as JSON.

        ``plant``: 'sim' (the sim block is the plant: its truth is known) or 'hardware' (no sim
        block: the arm's payload and friction are not the scenario's to say).
        """
        if plant not in ('sim', 'hardware'):
            raise ValueError(f"plant must be 'sim' or 'hardware', got {plant!r}")
        d = {'name': self.name, 'planner': self.planner, 'controller': self.controller}
        if plant == 'sim':
            d['sim'] = self.sim
        return json.dumps(d, sort_keys=True, default=float)

    def check(self, model: ScaraModel) -> Reference:
        """
        Every block validated and the path planned before anything starts.

        A ScenarioError naming the block and the parameter otherwise.  Returns the plan.
        """
        from path_planner.settings import SPECS as PLANNER
        from path_planner.trajectory import PathError
        from scara_sim.settings import SPECS as SIM
        from vsfuzzy_controller.settings import SPECS as CONTROLLER
        from vsfuzzy_params import ParameterError, validate

        for block, specs, values in (
            ('planner', PLANNER, self.planner),
            ('sim', SIM, self.sim),
            ('controller', CONTROLLER, self.controller),
        ):
            try:
                validate(specs, values, require_all=False)
            except ParameterError as exc:
                raise ScenarioError(f'scenario {self.name}, {block}: {exc}') from None
        try:
            ref = self.plan(model)
            build_plant(self.sim_parameters(ref), model)
        except (PathError, ParameterError, ValueError) as exc:
            raise ScenarioError(f'scenario {self.name}: {exc}') from None
        return ref

    def sim_parameters(self, ref: Reference) -> dict[str, Any]:
        """
        Return the simulator's parameters.

        The scenario's, the arm at rest on the path's first pose, and the run as long as the path.
        """
        params = dict(self.sim)
        params['initial_position'] = [float(v) for v in ref.theta[0]]
        params['duration'] = ref.samples * ref.sample_time
        return params


def tuned_params_file(law: str) -> Path:
    """
    Return the shipped tuned configuration of a law.

    (share/vsfuzzy_controller/config/tuned/LAW.yaml).
    """
    from ament_index_python.packages import get_package_share_directory

    path = (
        Path(get_package_share_directory('vsfuzzy_controller'))
        / 'config'
        / 'tuned'
        / f'{law}.yaml'
    )
    if not path.exists():
        known = sorted(p.stem for p in path.parent.glob('*.yaml'))
        raise ScenarioError(
            f"no tuned configuration '{law}' (shipped: {', '.join(known) or 'none'})"
        )
    return path
