# The paper's evaluation models (Section 7, Table 1) from the shared test meshes, read in place
# from ../shared/data/meshes (a model whose file is missing is skipped with a message):
#
#   snakemake --cores 2 --configfile config/paper.yaml
#
# Settings of the paper's evaluation setup (Section 7): isotropic remeshing to Table 1's face
# counts, layouts of about Table 1's patch counts (the automatic layout stands in for the paper's
# Lyon et al. quad meshes), w_align 0.1 (the default), and about as many iterations as Table 1's
# totals imply (total time / time per iteration: 180 to 390; 300 here, the convergence test may
# stop earlier). Expect hours on 2 cores: the models run one after the other at one thread each.
results: results/paper
skip_missing: true
optimize: {iterations: 300}
quads: {quads: 4000, quadriflow: true}

shapes:
  bunny:
    source: ../shared/data/meshes/bunny.obj
    faces: 6000
    layout: {method: auto, patches: 148}
  hand_remeshed:
    source: ../shared/data/meshes/hand.obj
    faces: 1480
    layout: {method: auto, patches: 78}
  hand:
    source: ../shared/data/meshes/hand.obj
    faces: 6400
    layout: {method: auto, patches: 78}
  bob:
    source: ../shared/data/meshes/bob.obj
    faces: 10642
    layout: {method: auto, patches: 87}
  kitten:
    source: ../shared/data/meshes/kitten_lowres.obj
    faces: 11320
    layout: {method: auto, patches: 198}
  spot:
    source: ../shared/data/meshes/spot.obj
    faces: 17018
    layout: {method: auto, patches: 206}
    # multi-resolution (Section 6): most iterations on a coarse remesh, then refine
    optimize: {coarse_faces: 6000, refine_iterations: 80}
