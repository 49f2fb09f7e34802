# Stage 5: co-segmentation (paper, Section 7.6): one layout on the two surfaces of each pair.


rule correspond:
    input:
        mesh_a=pair_file("a", "mesh.obj"),
        mesh_b=pair_file("b", "mesh.obj"),
        # the layout of shape a as it starts; correspond optimizes it on both surfaces
        layout=pair_file("a", "optimized/initial.json"),
    output:
        summary=f"{OUT}/pairs/{{pair}}/summary.json",
        maps=f"{OUT}/pairs/{{pair}}/maps.npz",
        picture=report(
            f"{OUT}/pairs/{{pair}}/segmentation.png",
            category=report_category["correspond"],
            subcategory="{pair}",
            caption="../report/segmentation.rst",
        ),
    params:
        args=correspond_args,
        folder=lambda wildcards, output: os.path.dirname(output.summary),
    log:
        f"{OUT}/pairs/{{pair}}/correspond.log",
    benchmark:
        f"{OUT}/benchmarks/correspond/{{pair}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt correspond --mesh-a {input.mesh_a:q} --mesh-b {input.mesh_b:q}"
        " --layout {input.layout:q} --out {params.folder:q} {params.args:q}"
        " --threads {threads} > {log:q} 2>&1"
