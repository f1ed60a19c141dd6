function [MFR, dAr, alpha_t] = sr_reflex(fmax, alpha0, x, xd, x0, xdel, xddel, q, b, Gp, Gd, ...
                                         variant, clip, allow_pushing)
% SR_REFLEX  Muscle with delayed PD reflex:
%   alpha(t) = alpha0 [1 + Gp (x(t-tau) - x0)/x0 + Gd xd(t-tau)/x0]   (clipped to [0, 1] if clip)
%   variant 'alpha_t': F = fmax alpha(t) [1 + q (x - x0)/x0 + b xd/x0]
%   variant 'alpha0' : F = fmax alpha(t) + fmax alpha0 [q (x - x0)/x0 + b xd/x0]
%   a negative (pushing) F is set to 0 unless allow_pushing; dAr = dF/dalpha0 of the expression
%   used (0 where alpha(t) is clipped for the alpha(t) factor, 0 where the force is set to 0).
gr = 1 + (Gp * (xdel - x0) + Gd * xddel) ./ x0;
at = alpha0 .* gr;
dat = gr .* ones(size(at));
if clip
  free = (at >= 0) & (at <= 1);
  at = min(max(at, 0), 1);
  dat(~free) = 0;
end
gp = 1 + (q * (x - x0) + b * xd) ./ x0;
if strcmp(variant, 'alpha_t')
  MFR = fmax .* at .* gp;
  dAr = fmax .* dat .* gp;
else
  MFR = fmax .* (at + alpha0 .* (gp - 1));
  dAr = fmax .* (dat + (gp - 1));
end
if ~allow_pushing
  push = MFR < 0;
  MFR(push) = 0; dAr(push) = 0;
end
alpha_t = at;
end
