"""Command line: ``adaptkin paper``, ``simulate``, ``robots``, ``identifiability``,
``identify``, ``check``, ``convert``, ``plan`` (and ``bench``, ``accuracy``, ``study``).

``paper`` and ``simulate`` write into ``--out DIR``: ``run.npz`` (schema in
:mod:`adaptkin.sim.run_result`), the paper's figures as PNG and a summary; ``identify`` writes its
report, results and calibrated URDFs there. Library errors are printed as one line and exit with
status 2.

The commands live in ``cli_simulate`` (paper, simulate), ``cli_robots`` (robots,
identifiability), ``cli_identify`` (identify), ``cli_check`` (check), ``cli_bag`` (ROS bags:
identify --bag, convert), ``cli_plan`` (plan), ``cli_studies`` (bench, accuracy) and
``cli_study`` (study); what they share (options, error handling) in ``cli_common``.
"""

from __future__ import annotations

import click

from adaptkin.apps.cli_bag import convert
from adaptkin.apps.cli_check import check
from adaptkin.apps.cli_identify import identify
from adaptkin.apps.cli_plan import plan
from adaptkin.apps.cli_robots import identifiability, robots
from adaptkin.apps.cli_simulate import paper, simulate
from adaptkin.apps.cli_studies import accuracy, bench
from adaptkin.apps.cli_study import study


@click.group(context_settings={"max_content_width": 120})
@click.version_option(package_name="adaptkin")
def main() -> None:
    """adaptkin: online identification of robot-arm geometry from URDF."""


for command in (
    paper, robots, identifiability, simulate, identify, check, convert, plan, bench, accuracy,
    study,
):  # fmt: skip
    main.add_command(command)

__all__ = ["main"]


if __name__ == "__main__":
    main()
