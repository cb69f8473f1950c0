"""The amputation modules stay small and simple: fewer lines in total than the seven modules the rule list
needed (1,980), and no function above cyclomatic complexity 15 (radon)."""

from __future__ import annotations

from pathlib import Path

from radon.complexity import cc_visit

PHYSIOLOGY = Path(__file__).resolve().parents[1] / "skills" / "physiology"
MODULES = ("amputation.py", "amputation_config.py", "body_proportions.py", "joint_uncertainty.py",
           "limb_decision.py", "triangulation.py", "view_registration.py")
RULE_LIST_LINES = 1980
MAX_COMPLEXITY = 15


def test_the_amputation_modules_are_shorter_than_the_rule_list_and_no_function_is_complex() -> None:
    lines = {name: len((PHYSIOLOGY / name).read_text().splitlines()) for name in MODULES}
    print(f"amputation modules: {sum(lines.values())} lines ({lines}), rule list had {RULE_LIST_LINES}")
    assert sum(lines.values()) < RULE_LIST_LINES
    blocks = [(name, block) for name in MODULES for block in cc_visit((PHYSIOLOGY / name).read_text())]
    worst = max(blocks, key=lambda item: item[1].complexity)
    print(f"most complex: {worst[0]} {worst[1].name} {worst[1].complexity}")
    too_complex = [f"{name}:{b.name} {b.complexity}" for name, b in blocks if b.complexity > MAX_COMPLEXITY]
    assert not too_complex, too_complex
