"""A run's scene as plain SUMO inputs, which `sumo-gui -c scene.sumocfg` opens without v2v-sim.

The files are the run's own: a byte copy of the network the run builds, the route file the run
hands SUMO (written by the same function), and a .sumocfg with the run's step, seed and SUMO
options. What the co-simulation adds on top of SUMO is not there: the AVs' TTC braking, the
sensors and V2V, the TraCI calls that hold vehicles in lane, and the pedestrians, whom the run
places every step (moveToXY). They become SUMO persons walking the same crossing at the same
speed, timed to step onto it when the run's pedestrian reaches the kerb (see _PERSONS_NOTE).
Each family writes its own (scenarios/paper/export.py, scenarios/density/export.py) with these
pieces.
"""

from __future__ import annotations

import shutil
import subprocess
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple
from xml.sax.saxutils import quoteattr

import sumolib

from analysis.io import atomic_write, write_text_atomic
from analysis.version import package_version
from scenarios.run_config import RunConfig
from scenarios.sumo.adapter import SumoError, SumoOptions
from sumo_net.geometry import CrossingInfo, RoadGeometry

# Fixed names (never built from the configuration), referenced from the .sumocfg by name.
NET_FILE, ROUTES_FILE, PERSONS_FILE = "scene.net.xml", "scene.rou.xml", "scene.ped.rou.xml"
CONFIG_FILE = "scene.sumocfg"
# The run's options that only quiet its output, or that the .sumocfg writes in their own section.
_NOT_PROCESSING = {"step-length", "seed", "no-step-log", "no-warnings", "duration-log.disable"}
# SUMO's striping model slows walkers at random by up to 20 % by default; the run's walk at 4 ft/s.
_NO_DAWDLING = {"pedestrian.striping.dawdling": "0"}
_EDGE_END_M = 0.5  # a person departs and arrives this far from its sidewalk's end at the crossing

CONTROL_NOTE = """Plain SUMO: the co-simulated control is absent. The AV's TTC braking, its sensing and V2V
run only inside v2v-sim; here SUMO drives the AVs by its own model, and their vType has
jmIgnoreJunctionFoeProb="1" (in the run the controller brakes for pedestrians, not SUMO),
so an AV does not yield to a pedestrian on a crossing."""
_PERSONS_NOTE = """Pedestrians: in the run each one is placed on its crossing every step (moveToXY). Here each
is a SUMO person walking from its sidewalk over the crossing to the far sidewalk at the run's
speed. It departs so that it steps onto the crossing when the run's pedestrian is at the kerb
(how long SUMO's person takes to get there was measured in SUMO on the empty network), so on
the crossing it is where the run's pedestrian is, to within a step, on the stripe SUMO walks it
on (off the crossing's centreline). Dawdling is off in the .sumocfg, so it keeps its speed.
Approximated: off the crossing it follows SUMO's walking-area path, and one that would depart
before t = 0 departs at 0, late."""
_NO_PRIORITY_NOTE = """This crossing has no priority (road.crossing_priority = false): SUMO's person waits at
the kerb for a gap in traffic, which the run's pedestrian never does, and then steps out later."""
HOLD_NOTE = "{who} may change lanes here; the run holds {them} in lane through TraCI."
WalkKey = tuple[str, int, float]  # what SUMO's walk to a crossing depends on: its edge, direction, speed


class Walk(NamedTuple):
    """One pedestrian: its crossing, direction (+1 north), speed, and the time (s) at which the
    run's pedestrian is at the kerb it steps off (its walk extended back, if it starts on the road).
    """

    person_id: str
    type_id: str
    crossing: CrossingInfo
    direction: int
    speed_mps: float
    kerb_s: float

    @property
    def key(self) -> WalkKey:
        return self.crossing.edge_id, self.direction, self.speed_mps


def header(config: RunConfig, notes: list[str]) -> str:
    text = "\n".join([f"Exported by v2v-sim {package_version()} from run {config.run_id()}.", *notes])
    return "<!-- " + text.replace("--", "- -").replace("\n", "\n     ") + "\n-->\n"  # "--" ends a comment


def _person_xml(geometry: RoadGeometry, walk: Walk, person_id: str, depart_s: float) -> str:
    # pedestrian_route: the eastbound edge into the crossing's node (south sidewalk), then the
    # westbound edge out of it (north sidewalk); a southbound walker walks them the other way.
    eastbound, westbound = walk.crossing.pedestrian_route
    start, end = geometry.edge_spans_m[eastbound]
    at_node = abs(end - start) - _EDGE_END_M
    north = walk.direction > 0
    edges = f"{eastbound} {westbound}" if north else f"{westbound} {eastbound}"
    return (
        f'  <person id={quoteattr(person_id)} type="{walk.type_id}" depart="{depart_s:.3f}"'
        f' departPos="{at_node if north else _EDGE_END_M:.2f}">\n    <walk edges={quoteattr(edges)}'
        f' speed="{walk.speed_mps:.4f}" arrivalPos="{_EDGE_END_M if north else at_node:.2f}"/>\n  </person>\n'
    )


def _leads_s(
    net_path: Path, geometry: RoadGeometry, walks: list[Walk], types: str, step_s: float
) -> dict[WalkKey, float]:
    """How long a SUMO person takes from its departure to its crossing, per walk key, measured by
    walking each once in plain SUMO on the empty network: the path over the walking area is
    SUMO's to draw, so it is measured rather than modelled.
    """
    probes = {f"probe{i}": walk for i, walk in enumerate({w.key: w for w in walks}.values())}
    leads: dict[WalkKey, float] = {}
    with tempfile.TemporaryDirectory(prefix="v2v-export-") as tmp:
        routes, fcd = Path(tmp) / "probe.rou.xml", Path(tmp) / "fcd.xml"
        persons = "".join(_person_xml(geometry, walk, pid, 0.0) for pid, walk in probes.items())
        routes.write_text(f"<routes>\n{types}{persons}</routes>\n")
        # No end time: SUMO stops once every probe has crossed (nothing holds them up).
        command = [sumolib.checkBinary("sumo"), "-n", str(net_path), "-r", str(routes), "--fcd-output",
                   str(fcd), "--step-length", f"{step_s}", "--no-step-log",
                   *(f"--{key}={value}" for key, value in _NO_DAWDLING.items())]  # fmt: skip
        result = subprocess.run(command, capture_output=True, text=True, check=False)
        if result.returncode != 0:
            raise SumoError(f"SUMO failed walking the crossings ({result.returncode}): {result.stderr}")
        for _, step in ET.iterparse(fcd):
            if step.tag == "timestep":
                for person in step.iter("person"):
                    walk = probes[person.get("id", "")]
                    if walk.key not in leads and person.get("edge") == walk.crossing.edge_id:
                        leads[walk.key] = float(step.get("time", "nan"))
                step.clear()
    if len(leads) < len(probes):
        raise SumoError("a SUMO person never reached its crossing")
    return leads


def persons_xml(config: RunConfig, net_path: Path, geometry: RoadGeometry, walks: list[Walk],
                 types: str, notes: list[str]) -> str:  # fmt: skip
    leads = _leads_s(net_path, geometry, walks, types, config.run.step_length_s) if walks else {}
    # SUMO reads a route file in departure order.
    departs = sorted((max(0.0, w.kerb_s - leads[w.key]), w.person_id, w) for w in walks)
    priority = [] if config.road.crossing_priority else [_NO_PRIORITY_NOTE]
    top = header(config, [CONTROL_NOTE, _PERSONS_NOTE, *priority, *notes])
    body = "".join(_person_xml(geometry, walk, walk.person_id, depart) for depart, _, walk in departs)
    return f"{top}<routes>\n{types}{body}</routes>\n"


def write_scene(config: RunConfig, out_dir: Path, net_path: Path, files: dict[str, str], options: SumoOptions,
           end_s: float, notes: list[str]) -> list[Path]:  # fmt: skip
    """Write the network, `files` (route files by name), then the .sumocfg, last so that a .sumocfg
    on disk has its inputs beside it. Returns the paths in that order.
    """
    args = options.arguments()  # the run's own: "--key value" pairs
    run = dict(zip((a.removeprefix("--") for a in args[0::2]), args[1::2], strict=True))
    processing = {k: v for k, v in run.items() if k not in _NOT_PROCESSING} | _NO_DAWDLING
    sumocfg = (
        f"{header(config, [CONTROL_NOTE, *notes])}<configuration>\n  <input>\n"
        f'    <net-file value="{NET_FILE}"/>\n    <route-files value="{",".join(files)}"/>\n  </input>\n'
        f'  <time>\n    <begin value="0"/>\n    <end value="{end_s:.2f}"/>\n'
        f'    <step-length value="{run["step-length"]}"/>\n  </time>\n  <processing>\n'
        + "".join(f'    <{key} value="{value}"/>\n' for key, value in processing.items())
        + f'  </processing>\n  <random_number>\n    <seed value="{run["seed"]}"/>\n  </random_number>\n'
        "</configuration>\n"
    )

    def copy_net(tmp: Path) -> None:
        shutil.copyfile(net_path, tmp)  # byte for byte: the very network the run uses

    written = [out_dir / NET_FILE]
    atomic_write(written[0], copy_net)
    for name, text in {**files, CONFIG_FILE: sumocfg}.items():
        write_text_atomic(out_dir / name, text)
        written.append(out_dir / name)
    return written
