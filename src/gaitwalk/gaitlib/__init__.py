"""The walking model as plain data and pure functions.

Conventions, written once for the whole library (file formats convert at the edges, in
:mod:`gaitwalk.io`):

- right-handed, **Y up**, lengths in **metres**, time in **seconds**;
- quaternions are **xyzw** arrays of shape ``(..., 4)``;
- a character faces **+Z**, so its left is **+X**; the canonical clip walks along +Z;
- per-frame data is struct-of-arrays: ``(F, ...)`` arrays, never a list of per-frame objects.

This package never imports typer, rich or a file-format library.
"""
