# Stage 1: the surface (a built-in shape or a mesh file, remeshed) and its initial layout.


rule mesh:
    input:
        source_input,
    output:
        f"{OUT}/{{shape}}/mesh.obj",
    params:
        args=mesh_args,
    log:
        f"{OUT}/{{shape}}/logs/mesh.log",
    benchmark:
        f"{OUT}/benchmarks/mesh/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "python -m pipeline.prepare_mesh {params.args:q} --out {output:q} 2> {log:q}"


rule layout:
    input:
        mesh=shape_file("mesh.obj"),
        given=layout_input,
    output:
        f"{OUT}/{{shape}}/layout_initial.obj",
    params:
        command=layout_command,
    log:
        f"{OUT}/{{shape}}/logs/layout.log",
    benchmark:
        f"{OUT}/benchmarks/layout/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "{params.command:q} > {log:q} 2>&1"


rule render_initial:
    input:
        mesh=shape_file("mesh.obj"),
        layout=shape_file("layout_initial.obj"),
    output:
        report(
            f"{OUT}/{{shape}}/initial.png",
            category=report_category["layout"],
            subcategory="{shape}",
            caption="../report/initial.rst",
        ),
    log:
        f"{OUT}/{{shape}}/logs/render_initial.log",
    benchmark:
        f"{OUT}/benchmarks/render_initial/{{shape}}.tsv"
    conda:
        ENV
    shell:
        "layoutopt render --mesh {input.mesh:q} --layout {input.layout:q} --out {output:q}"
        " --threads {threads} 2> {log:q}"
