"""RayTree's panels: Properties > Render (settings, buttons, last render) and > Material."""

from __future__ import annotations

import bpy

from . import engine, jobs
from .core import table
from .export import GLASS_DEPTH, calibrated_material, material_to_paper, refracts
from .mesh_compare import last_comparison
from .props import label
from .registration import classes_factory


class RayTreePanel:
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    COMPAT_ENGINES = {"RAYTREE"}

    @classmethod
    def poll(cls, context):
        return context.engine in cls.COMPAT_ENGINES


class RAYTREE_PT_render(RayTreePanel, bpy.types.Panel):
    bl_label = "RayTree"
    bl_context = "render"

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        s = context.scene.raytree
        col = layout.column()
        col.prop(s, "algorithm", text="F12 Algorithm")
        # Always active: the B buttons below use it whatever F12's algorithm is.
        col.prop(s, "mesh", text="Mesh Size (B)")
        col.prop(s, "max_depth")
        col.prop(s, "glass_depth")
        _glass_line(col, s)
        col.prop(s, "visibility")
        col.prop(s, "shading")
        row = col.row()
        row.active = s.shading == "CALIBRATED"
        row.prop(s, "area_samples")
        row = col.row()
        row.active = not s.scheduler.strip()  # (a cluster's workers replace the local ones)
        row.prop(s, "workers")
        col.prop(s, "scheduler", text="Dask Cluster")  # ("Dask Scheduler" is cut short)
        col.prop(s, "octree_search")
        _world_rows(col, s, context.scene)
        col.prop(s, "emission_lights")
        r = context.scene.render
        pct = r.resolution_percentage
        col.label(
            text=f"{r.resolution_x * pct // 100} x {r.resolution_y * pct // 100} px (Format)",
            icon="IMAGE_DATA",
        )


# The panel's glass check reads at most this many materials (it runs at every redraw).
GLASS_CHECK_MATERIALS = 256


def _has_glass():
    """Whether a used material of the file refracts (export.refracts), in either mapping."""
    for mat in list(bpy.data.materials)[:GLASS_CHECK_MATERIALS]:
        if mat.users and (
            refracts(material_to_paper(mat, [])) or refracts(calibrated_material(mat, []))
        ):
            return True
    return False


def _glass_line(col, s):
    """What the depth does to glass (export._raise_depth_for_glass): said where it matters."""
    if s.max_depth >= GLASS_DEPTH or not _has_glass():
        return
    if s.glass_depth:
        col.label(text=f"Glass: rendered at depth {GLASS_DEPTH}", icon="INFO")
    else:
        col.label(text=f"Glass is black below depth {GLASS_DEPTH}", icon="ERROR")


def _world_rows(col, s, scene):
    """The World choice, and the paper's own colours where they are used."""
    col.prop(s, "world_source")
    custom = s.world_source == "CUSTOM"
    if not custom and scene.world is None:
        col.label(text="No world: these colours", icon="INFO")
    if custom or scene.world is None:
        col.prop(s, "ambient")
        col.prop(s, "background")
    if custom and s.shading == "CALIBRATED":
        col.label(text="Calibrated: the world", icon="INFO")


class RayTreeRenderSubPanel(RayTreePanel):
    bl_context = "render"
    bl_parent_id = "RAYTREE_PT_render"


class RAYTREE_PT_buttons(RayTreeRenderSubPanel, bpy.types.Panel):
    bl_label = "Render into Image"

    def draw(self, context):
        layout = self.layout
        s = context.scene.raytree
        # A button per algorithm of the core's table, a row per kind: the paper's A and B, then
        # B-adaptive, then C and D with the octree (rows of two fit the panel's width).
        col = layout.column(align=True)
        kinds = dict.fromkeys((a.search, a.adaptive) for a in table.TABLE)
        for kind in kinds:
            row = col.row(align=True)
            for a in (a for a in table.TABLE if (a.search, a.adaptive) == kind):
                op = row.operator(
                    "raytree.render",
                    text=f"Render {label(a.identifier, s.mesh)}",
                    icon="MESH_GRID" if a.needs_mesh else "RENDER_STILL",
                )
                op.algorithm, op.mesh = a.identifier, s.mesh
        box = layout.box()
        if s.last_summary:
            # Two lines, so that the default Properties width shows all of it.
            name, _, numbers = s.last_summary.partition(": ")
            box.label(text=name, icon="INFO")
            box.label(text=numbers)
            box.label(text="In Render Result (F11 shows it)")
        else:
            box.label(text="No RayTree render yet")
        last = engine.LAST
        if last.get("status") == "ok":
            box.label(text=f"Last F12 ({last['label']}): see the render window stats")
        elif last.get("status") == "error":
            box.label(text=f"Last F12 failed: {last['message']}", icon="ERROR")
        elif last.get("status") == "cancelled":
            box.label(text="Last F12 was cancelled", icon="CANCEL")
        layout.operator("raytree.export_scene", text="Export Scene JSON...", icon="EXPORT")


class RAYTREE_PT_compare(RayTreeRenderSubPanel, bpy.types.Panel):
    bl_label = "Compare"

    def draw(self, context):
        layout = self.layout
        s = context.scene.raytree
        layout.prop(s, "compare_dir", text="Folder")
        if jobs.ACTIVE - {"raytree.render"}:
            layout.label(text="Comparing in the background: Esc cancels", icon="SORTTIME")
        layout.operator(
            "raytree.compare_mesh_sizes", text="Compare Mesh Sizes (n = 2..8)", icon="GRAPH"
        )
        last = last_comparison(s)
        if last:
            col = layout.column(align=True)
            for line in last["lines"]:
                # "B n=4: 0.12 s (x3.1), RMSE 1.2e-03": the name, then the numbers, in two
                # columns, so that the default Properties width shows every line whole.
                name, _, numbers = line.partition(": ")
                split = col.split(factor=0.38, align=True)
                split.label(text=name)
                split.label(text=numbers)
            col.label(text="Report:", icon="FILE_FOLDER")
            col.label(text=last["folder"])
        # The Cycles comparison's operator is cycles_compare.py's.
        layout.operator(
            "raytree.compare_cycles", text="Compare with Cycles", icon="SHADING_RENDERED"
        )
        # cycles_compare.py keeps its last result's numbers in scene.raytree["last_cycles_compare"].
        cycles = s.get("last_cycles_compare")
        if isinstance(cycles, str) and cycles:
            col = layout.column(align=True)
            for part in cycles.split("; "):
                col.label(text=part)


class RAYTREE_PT_material(RayTreePanel, bpy.types.Panel):
    bl_label = "RayTree"
    bl_context = "material"

    @classmethod
    def poll(cls, context):
        return super().poll(context) and context.material is not None

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.use_property_decorate = False
        mat = context.material
        s = mat.raytree
        layout.prop(s, "use_override", text="Override")
        col = layout.column()
        if s.use_override:
            for name in ("ka", "kd", "ks", "shininess", "kt", "ior"):
                col.prop(s, name)
        else:
            mapped = material_to_paper(mat, [])
            col.label(text="Mapped from the material:")
            col.label(text=f"ka {mapped['ka']:.3f}  kd {mapped['kd']:.3f}  ks {mapped['ks']:.3f}")
            col.label(
                text=f"shininess {mapped['shininess']:.1f}  kt {mapped['kt']:.3f}  "
                f"ior {mapped['ior']:.3f}"
            )


classes = (RAYTREE_PT_render, RAYTREE_PT_buttons, RAYTREE_PT_compare, RAYTREE_PT_material)
register, unregister = classes_factory(classes)
