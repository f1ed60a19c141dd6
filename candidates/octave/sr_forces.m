function g = sr_forces(m, d, M, E, F)
% SR_FORCES  Generalised forces of the muscles (per unit tension), the load and the discs.
%   g = sr_forces(m, d, M, E, F); d = sr_dynamics(m, x) (its kinematics and Jacobians),
%   M the anatomy matrix, E the load matrix, F (loads x 3) the load forces in N (sr_loads).
%   g.ML, g.MV, g.dML (90 x 18): muscle lengths, velocities, d ML / d theta;
%   g.Qunit (18 x 90) = -dML': Q of each muscle at 1 N tension (virtual work);
%   g.Q_load (18): sum over loads of J_p' F, p the load's origin point (where it acts);
%   g.Q_disc (18): sum_b W_b' tau_b, tau_b = M_b - M_(b-1) the net disc moment on body b
%                  (+ from the disc under it, - from the disc above), g.discs (sr_discs).
[~, g.ML, g.MV, g.dML] = sr_anatomy(d.k, M, d.Jo);
g.Qunit = -g.dML.';
g.Q_load = zeros(18, 1);
for j = 1:size(E, 1)
  g.Q_load = g.Q_load + sr_point_jacobian(d.k, d.Jo, E(j, 2:4).', E(j, 5)).' * F(j, :).';
end
g.discs = sr_discs(m, d.k);
tau = g.discs.moments - [zeros(1, 3); g.discs.moments(1:5, :)];
g.Q_disc = zeros(18, 1);
for b = 1:6
  g.Q_disc(3*b-2:3*b) = d.k.W(:, :, b).' * tau(b, :).';
end
end
