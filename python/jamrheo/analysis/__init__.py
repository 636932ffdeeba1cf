"""Analysis of tables of steady-state points: everything downstream of the results table.

This half of the package never runs the engine. Its input is a :class:`~jamrheo.analysis.table.StateTable`
(from a CSV such as the one :mod:`jamrheo.sweep` writes, or from records), so it works the same on
jamrheo's runs, on another code's runs and on synthetic data (:mod:`jamrheo.testing`).

``table``      the table itself: columns, validation, CSV in and out
``model``      the paper's blended rheology (Eqs. 4-15) and its constants (Tables I-II)
``fitting``    least-squares fits of phi_c and the model constants, with honest errors
``phic``       phi_c three ways: fluctuation peak, separatrix of the isochores, joint fit
``regimes``    local slopes d ln p / d ln rate and the regime of every point
``collapse``   scaling collapses of p (Eq. 4) and of the stress ratio (Fig. 8b)
``refit``      beyond the paper: the blended form refitted across mu, saved to and loaded from JSON
``plots``      the paper's figures (matplotlib, no pyplot)

The submodules are not imported here: ``plots`` pulls in matplotlib and the command line imports
only what a subcommand needs.
"""
