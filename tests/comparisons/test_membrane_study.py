"""The closed-membrane section (comparisons.studies.membrane): its table's commands give its numbers."""

import json
import shlex

import pytest

from comparisons.cli import main
from comparisons.studies import membrane as study


@pytest.mark.parametrize("name, mode", [("segments+correction", 2), ("nodes", 3)])
def test_the_table_s_printed_command_gives_its_row_s_rate_error_to_the_printed_digits(name, mode, tmp_path):
    command = study.membrane_only_command(name, mode)
    assert command.startswith("pvcell run cell-relaxation ")
    out = tmp_path / "r"
    assert main([*shlex.split(command)[1:], "--no-vtk", "--quiet", "--out", str(out)]) == 0
    from_command = json.loads((out / "result.json").read_text())["errors"]["decay_rate_rel"]
    in_table = study._rates(name)[0 if mode == 2 else 1]
    # The table prints the error as a percentage to two decimals; the same run gives the same bits.
    assert f"{from_command:.2%}" == f"{in_table:.2%}"
    assert from_command == in_table
