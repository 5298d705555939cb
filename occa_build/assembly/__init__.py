"""Assembly: pre-assembly groups, assembly order, hanging points and the printable guide.

Pure functions of a :class:`~occa_build.assembly.kit.Kit` (strips and rivets as arrays)::

    grouping = partition(kit, n_groups, box)          # groups.py
    order = plan(kit, grouping)                       # sequence.py
    hanging = suspend(kit, n_points)                  # suspension.py
    guide = render_guide(kit, grouping, order, hanging, GuideInfo(...))   # guide.py
"""

from occa_build.assembly.groups import Grouping, GroupingError, partition
from occa_build.assembly.guide import Guide, GuideInfo, guide_html, guide_pdf, render_guide
from occa_build.assembly.kit import BomRow, Kit, KitError, kit_from_quadmesh, ribbon_quads
from occa_build.assembly.sequence import Plan, plan
from occa_build.assembly.suspension import Suspension, SuspensionError, suspend

__all__ = ["BomRow", "Grouping", "GroupingError", "Guide", "GuideInfo", "Kit", "KitError", "Plan", "Suspension",
           "SuspensionError", "guide_html", "guide_pdf", "kit_from_quadmesh", "partition", "plan", "render_guide",
           "ribbon_quads", "suspend"]
