"""A sumocfg run's scene as plain SUMO files (`v2v-sim export`): the scenario's own inputs, copied
under fixed names, and a .sumocfg with the run's window, step, seed and collision checks (every
other option the user's), which `sumo-gui -c scene.sumocfg` opens without v2v-sim. The
co-simulated control is absent there: the AVs are SUMO's own cars, driven and yielding as SUMO's
model does."""

from __future__ import annotations

import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

from analysis.io import atomic_write, write_text_atomic
from scenarios.run_config import RunConfig
from scenarios.sumo.export import CONFIG_FILE, header
from scenarios.sumocfg.scenario import read_scenario, window_s
from scenarios.sumocfg.table import SumocfgConfig

INPUTS = "inputs"
"""The folder the scenario's files are copied into, each under a fixed name (net, routes_N,
additional_N, with its .xml or .xml.gz ending): no output path is built from a name in a file."""

NOTE = """Plain SUMO: the co-simulated control is absent. In the run, AVs are chosen among the cars
(by vType or by a hash of the run's seed and the vehicle id), their SUMO driver ignores
pedestrians and the controller brakes for them with sensing and V2V; here every car is SUMO's
own and yields to pedestrians as SUMO's model does."""


def _ending(path: Path) -> str:
    return ".xml.gz" if path.name.endswith(".gz") else ".xml"


def export_sumocfg(config: RunConfig, out_dir: Path) -> list[Path]:
    """Write the scene into out_dir; return the files written."""
    table: SumocfgConfig = config.table("sumocfg")
    scenario = read_scenario(table.path)
    begin_s, end_s = window_s(scenario, table.begin_s, table.end_s)
    inputs = out_dir / INPUTS
    inputs.mkdir(parents=True, exist_ok=True)
    written: list[Path] = []

    def copy(source: Path, stem: str) -> str:
        target = inputs / f"{stem}{_ending(source)}"
        atomic_write(target, lambda tmp: shutil.copyfile(source, tmp))
        written.append(target)
        return f"{INPUTS}/{target.name}"

    root = ET.parse(scenario.path).getroot()
    values = {
        ("input", "net-file"): copy(scenario.net_file, "net"),
        ("input", "route-files"): ",".join(
            copy(p, f"routes_{i}") for i, p in enumerate(scenario.route_files)
        ),
        ("input", "additional-files"): ",".join(
            copy(p, f"additional_{i}") for i, p in enumerate(scenario.additional_files)
        ),
        ("time", "begin"): repr(begin_s),  # every digit: the exported window is the run's
        ("time", "end"): repr(end_s),
        ("time", "step-length"): repr(config.run.step_length_s),
        ("random_number", "seed"): str(config.run.seed % 2**31),
        ("processing", "collision.check-junctions"): "true",
        ("processing", "collision.action"): "warn",
        ("processing", "intermodal-collision.action"): "warn",
    }
    for (section, key), value in values.items():
        if not value:
            continue
        node = root.find(section)
        if node is None:
            node = ET.SubElement(root, section)
        option = node.find(key)
        if option is None:
            option = ET.SubElement(node, key)
        option.set("value", value)
    # A file the copy does not carry would point nowhere: other inputs, and sumo-gui's own settings.
    node = root.find("input")
    for option in list(node if node is not None else ()):
        if ("input", option.tag) not in values and node is not None:
            node.remove(option)
    for gui in root.findall("gui_only"):
        root.remove(gui)
    ET.indent(root)
    target = out_dir / CONFIG_FILE
    write_text_atomic(target, header(config, [NOTE]) + ET.tostring(root, encoding="unicode") + "\n")
    written.append(target)
    return written
