release_residual:
  dv_along_m_s: 0.058
  dv_up_m_s: -0.109
  dw_flip_rad_s: 0.035
