"""The report's section on the spring-mass-damper analogy (thesis §3.2): the heat maps, the law
from the gains to the equivalent system, the chosen gains, and the swept grids as CSV files."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import TABLE_DIR, Block, CsvFile, Figure, Heading, Paragraph, table
from recoilctl.report.format import flatten, format_value
from recoilctl.report.tuning_figures import table_axes


def grid_csv(quantity: str, method: str, grid: list[list[Any]]) -> CsvFile:
    """One swept grid (``results["tuning"]["tables"][quantity][method]``) as its CSV file.

    The file is the grid as stored: the header row is the header cell and the column gains,
    each following row a row gain and its values, an empty cell where there is no fit.
    """
    axes = table_axes(grid[0][0])
    shape = f"{len(grid) - 1} x {len(grid[0]) - 1}"
    description = (f"{axes['q']} [{axes['qu']}] over {axes['r']} [{axes['ru']}] (rows) x "
                   f"{axes['c']} [{axes['cu']}] (columns), {method} fit, {shape} grid; an "
                   "empty cell has no second-order fit.")
    return CsvFile(f"{TABLE_DIR}/tuning_{quantity}_{method}.csv", description,
                   tuple(tuple(row) for row in grid))


def tuning_blocks(results: Mapping[str, Any]) -> list[Block]:
    """Heat maps, gains-to-equivalent law, chosen gains, and each swept grid (kept in a CSV)."""
    tuning = results.get("tuning")
    blocks: list[Block] = [Heading(2, "Spring-mass-damper analogy (thesis §3.2)")]
    if not tuning:
        return blocks + [Paragraph("The study has no tuning section.")]
    blocks.append(Figure("tuning", "Damping ratio and damped frequency of the swept channel "
                         "over the gain grid (equivalents of thesis Figs. 3.16 and 3.17); "
                         "blank cells have no second-order fit; the star marks the chosen "
                         "gains."))
    rel = tuning.get("relationship") or {}
    laws = [rel[q] for q in ("k_eq", "c_eq", "i_eq") if q in rel]
    if laws:
        blocks.append(Paragraph(
            f"Gains-to-equivalent-system law from the {rel.get('method')} fit on "
            f"{format_value(rel.get('points'))} grid points: "
            "q = const + per_kp_theta kp_theta + per_kd_theta kd_theta."))
        blocks.append(table("Relationship between the gains and the equivalent system",
                            ("quantity", "const", "per kp_theta", "per kd_theta",
                             "residual [1]", "unit"),
                            ((q["quantity"], q["const"], q["per_kp_theta"], q["per_kd_theta"],
                              q["residual"], q["units"]["const"]) for q in laws)))
    if tuning.get("choice"):
        blocks.append(table("Chosen equivalent system and gains (steps 5-6)",
                            ("item", "value"), flatten(tuning["choice"])))
    if tuning.get("gains"):
        blocks.append(table("Tuned controller gains", ("gain", "value"),
                            flatten(tuning["gains"])))
    grids = [(q, method, grid) for q, by_method in (tuning.get("tables") or {}).items()
             for method, grid in by_method.items()]
    if grids:
        blocks.append(Heading(3, "Swept grids"))
    for quantity, method, grid in grids:
        axes = table_axes(grid[0][0])
        blocks.append(table(f"{grid[0][0]}, {method} fit",
                            [f"{axes['r']} \\ {axes['c']}"]
                            + [format_value(v) for v in grid[0][1:]], grid[1:],
                            collapsed=True, csv=grid_csv(quantity, method, grid)))
    return blocks
