function d = sr_dynamics(m, x)
% SR_DYNAMICS  Mass matrix, gravity and Coriolis/centrifugal vectors, partial velocities.
%   d = sr_dynamics(m, x): Mm (18x18), Gm (18x1), Cm (18x1) with Mm theta_dd + Cm + Gm = Q,
%   Gl, Gr (108 x 3, row 18 b + i (0-based) = d v_(O_b)/d theta_dot_i, d omega_b/d theta_dot_i).
% Lagrange with KE = sum 1/2 m |v_com|^2 + 1/2 w' (R I R') w, PE = sum m g z_com:
%   Mm = sum_b m_b Jc' Jc + Jw' R_b I_b R_b' Jw;  Gm = dPE/dtheta = sum_b m_b g Jc(3,:)'
%   Cm_i = sum_jk (dM_ij/dtheta_k - 1/2 dM_jk/dtheta_i) thd_j thd_k (Christoffel form), the
%   derivatives of Mm by complex steps (exact to round-off: no subtraction).
x = x(:);
th = x(1:18); thd = x(19:36);
[Mm, Gm, k, Jo, Jw] = mass_gravity(m, th);
h = 1e-20;
Mdot = imag(mass_gravity(m, th + 1i * h * thd)) / h;     % sum_k dM/dtheta_k thd_k
C2 = zeros(18, 1);
for i = 1:18
  e = zeros(18, 1); e(i) = 1i * h;
  dMi = imag(mass_gravity(m, th + e)) / h;
  C2(i) = 0.5 * (thd.' * dMi * thd);
end
d.Mm = Mm; d.Gm = Gm; d.Cm = Mdot * thd - C2;
d.Gl = zeros(108, 3); d.Gr = zeros(108, 3);
for b = 1:6
  d.Gl(18*(b-1)+(1:18), :) = Jo(:, :, b).';
  d.Gr(18*(b-1)+(1:18), :) = Jw(:, :, b).';
end
end

function [Mm, Gm, k, Jo, Jw] = mass_gravity(m, th)
k = sr_kin(m, [th; zeros(18, 1)]);
[Jo, Jc, Jw] = sr_jacobians(m, k);
Mm = zeros(18); Gm = zeros(18, 1);
for b = 1:6
  Rb = k.R(:, :, b);
  IN = Rb * diag(m.I(:, b)) * Rb.';
  Mm = Mm + m.mass(b) * (Jc(:, :, b).' * Jc(:, :, b)) + Jw(:, :, b).' * IN * Jw(:, :, b);
  Gm = Gm + m.mass(b) * m.g * Jc(3, :, b).';
end
end
