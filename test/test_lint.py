"""The linters ament runs: flake8 (line length 99) and pep257 docstrings."""

from pathlib import Path
import subprocess
import sys

import pytest

pytestmark = pytest.mark.unit

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ['adept_common', 'adept_sim', 'adept_nac', 'assembly_supervisor', 'assembly_records',
            'assembly_rigs']
# ament_pep257's default ignore list.
PEP257_IGNORE = 'D100,D101,D102,D103,D104,D105,D106,D107,D203,D212,D404'


def run(args):
    return subprocess.run([sys.executable, '-m'] + args, cwd=ROOT, capture_output=True,
                          text=True)


def test_flake8():
    result = run(['flake8', *PACKAGES, 'test', 'bench', 'setup.py'])
    assert result.returncode == 0, result.stdout + result.stderr


def test_pep257():
    result = run(['pydocstyle', '--convention=pep257', f'--add-ignore={PEP257_IGNORE}',
                  *PACKAGES])
    assert result.returncode == 0, result.stdout + result.stderr
