"""The stages of the paper's seam detector (docs/conventions.md, 'The method'), one module each.

Each stage is a plain function on arrays; :mod:`pipeline.methods.paper` chains
them. Equation numbers refer to Rezaee, Safdari, Fazli, *Automatic Path
Planning for GMAW Welding on Locomotive Bogie in Low Contrast by Welding Robot*.
"""
