"""RayTree's panels: Properties > Render (settings, buttons, last render) and > Material."""

from __future__ import annotations

import bpy

from . import engine
from .export import material_to_paper
from .mesh_compare import last_comparison
from .operators import COMPARE_CYCLES_IDNAME
from .props import ALGORITHMS, CORE_ALGORITHM, WITHOUT_MESH, image_name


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
        sub = col.column()
        sub.active = CORE_ALGORITHM[s.algorithm] not in WITHOUT_MESH
        sub.prop(s, "mesh")
        col.prop(s, "max_depth")
        col.prop(s, "visibility")
        col.prop(s, "shading")
        col.prop(s, "workers")
        col.prop(s, "ambient")
        col.prop(s, "background")
        r = context.scene.render
        pct = r.resolution_percentage
        col.label(
            text=f"{r.resolution_x * pct // 100} x {r.resolution_y * pct // 100} px (Format)",
            icon="IMAGE_DATA",
        )


class RAYTREE_PT_buttons(RayTreePanel, bpy.types.Panel):
    bl_label = "Render into Image"
    bl_context = "render"
    bl_parent_id = "RAYTREE_PT_render"

    def draw(self, context):
        layout = self.layout
        s = context.scene.raytree
        col = layout.column(align=True)
        row = col.row(align=True)
        op = row.operator("raytree.render", text="Render A", icon="RENDER_STILL")
        op.algorithm, op.mesh = "A", s.mesh
        op = row.operator("raytree.render", text=f"Render B n={s.mesh}", icon="MESH_GRID")
        op.algorithm, op.mesh = "B", s.mesh
        op = col.operator("raytree.render", text=f"Render B adaptive n={s.mesh}")
        op.algorithm, op.mesh = "B_ADAPTIVE", s.mesh
        # Any further algorithm of the core (e.g. C and D, A and B with an octree).
        extra = [item[0] for item in ALGORITHMS if item[0] not in ("A", "B", "B_ADAPTIVE")]
        if extra:
            row = col.row(align=True)
            for enum in extra:
                op = row.operator("raytree.render", text="Render " + image_name(enum, s.mesh)[8:])
                op.algorithm, op.mesh = enum, s.mesh
        box = layout.box()
        if s.last_summary:
            box.label(text=s.last_summary, icon="INFO")
        else:
            box.label(text="No RayTree render yet: images go to " + image_name("A", s.mesh))
        last = engine.LAST
        if last.get("status") == "ok":
            box.label(text=f"Last F12 ({last['label']}): see the render window stats")
        elif last.get("status") == "error":
            box.label(text=f"Last F12 failed: {last['message']}", icon="ERROR")
        elif last.get("status") == "cancelled":
            box.label(text="Last F12 was cancelled", icon="CANCEL")
        layout.operator("raytree.export_scene", text="Export Scene JSON...", icon="EXPORT")


class RAYTREE_PT_compare(RayTreePanel, bpy.types.Panel):
    bl_label = "Compare"
    bl_context = "render"
    bl_parent_id = "RAYTREE_PT_render"

    def draw(self, context):
        layout = self.layout
        s = context.scene.raytree
        layout.prop(s, "compare_dir", text="Folder")
        layout.operator(
            "raytree.compare_mesh_sizes", text="Compare Mesh Sizes (n = 2..8)", icon="GRAPH"
        )
        last = last_comparison(s)
        if last:
            col = layout.column(align=True)
            for line in last["lines"]:
                col.label(text=line)
            col.label(text=f"Report: {last['folder']}", icon="FILE_FOLDER")
        # The Cycles comparison (its own module, cycles_compare.py) owns this operator; without
        # that module a stand-in reports that it is not available.
        layout.operator(COMPARE_CYCLES_IDNAME, text="Compare with Cycles", icon="SHADING_RENDERED")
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


CLASSES = (RAYTREE_PT_render, RAYTREE_PT_buttons, RAYTREE_PT_compare, RAYTREE_PT_material)


def register():
    for cls in CLASSES:
        bpy.utils.register_class(cls)


def unregister():
    for cls in reversed(CLASSES):
        bpy.utils.unregister_class(cls)
