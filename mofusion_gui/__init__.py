"""MoFusion Studio's Qt application: reusable views (``mofusion_gui.views``) and the app shell.

Everything under this package may import PySide6, pyqtgraph and pyvista; ``core`` never does.
"""
import sys

# Mesa's software OpenGL (llvmpipe) and triton, which CUDA builds of torch bring, each load their own LLVM: once the
# 3D view had drawn, importing triton crashed the process (a segfault in libtriton, measured with torch 2.14.1+cu130
# under Xvfb; diffusers' schedulers import it through torch._dynamo). The app never compiles kernels, so torch is
# told here that there is no triton (torch.utils._triton.has_triton_package() is then False).
sys.modules.setdefault("triton", None)
