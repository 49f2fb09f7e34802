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
        # compatible quad meshes: one set of chord integers, vertex i of one is vertex i of the other
        quads_a=f"{OUT}/pairs/{{pair}}/quads_a.obj",
        quads_b=f"{OUT}/pairs/{{pair}}/quads_b.obj",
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


# Compatible quad meshes of a collection: the reference's layout on every shape, one set of chord
# integers on all (layoutopt collection).


rule collection:
    input:
        mesh_a=collection_file("mesh.obj"),
        meshes_b=collection_meshes,
        layout=collection_file("optimized/initial.json"),
    output:
        summary=f"{OUT}/collections/{{collection}}/summary.json",
        quads_a=f"{OUT}/collections/{{collection}}/quads_a.obj",
    params:
        args=collection_args,
        folder=lambda wildcards, output: os.path.dirname(output.summary),
    log:
        f"{OUT}/collections/{{collection}}/collection.log",
    benchmark:
        f"{OUT}/benchmarks/collection/{{collection}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt collection --mesh-a {input.mesh_a:q} --mesh-b {input.meshes_b:q}"
        " --layout {input.layout:q} --out {params.folder:q} {params.args:q}"
        " --threads {threads} > {log:q} 2>&1"
